#pragma once
/// Implicit behaviour cloning (Florence et al., CoRL 2021): an energy network E(o, a) over a chunk of H
/// actions, trained with InfoNCE against counter-examples drawn uniformly in the action box, acting by
/// minimizing the energy with derivative-free optimization (DFO) or Langevin MCMC.
///
///   IbcConfig config = LoadYamlFile<IbcConfig>("baselines/configs/ibc.yaml", "ibc");
///   DemoDataset data("demos.h5", IbcPolicy::DatasetOptions(config, "state"));
///   IbcPolicy policy(config, MakePolicyMetadata("ibc", "", "state", data, task_name, task_yaml));
///   policy.Train(data, run_options);                 // RunTraining + checkpoint in run_options.out_dir
///   std::unique_ptr<LearnedPolicy> same = Policies().Load(run_options.out_dir);   // apps/policies.h
///   same->Reset(seed);  Eigen::VectorXf a = same->Act(obs);   // receding horizon (ChunkedPolicy)
///
/// Model: z = encoder(normalize(window)) (perception/encoders.h; latent_dim rows), a = the flattened
/// chunk ((H na) rows, rows k na .. k na + na - 1 = action k, normalized actions in [-1, 1]); the energy
/// E(o, a) = energy_mlp([z; a]) (one output; low energy = likely action).
/// Loss (InfoNCE): per sample, the demonstrated chunk a_0 and K = num_counter_examples chunks a_1 .. a_K
/// drawn uniformly in [-1, 1]^(H na); logits l_j = -E(o, a_j) / temperature; loss = mean over the batch of
/// -log softmax(l)_0. Counter-examples come from ctx.rng in training (the trainer's augmentation stream)
/// and, without ctx.rng (validation), from an Rng seeded by the sample's (episode, step).
///
/// Inference (PredictChunk / Optimize), from the policy's Rng seeded by Reset(seed) (an episode is a pure
/// function of the checkpoint, the seed and the observations):
/// - "dfo" (IBC's derivative-free optimizer): a population of dfo.samples chunks, uniform in the box;
///   dfo.iterations times: energies -> p = softmax(-E / temperature) -> resample the population with
///   replacement by p (inverse CDF of Uniform draws) -> add N(0, sigma^2) noise and clip to the box,
///   sigma starting at dfo.noise_scale and multiplied by dfo.noise_shrink after each iteration. Result:
///   the member of the final population with the lowest energy (the first one on ties).
/// - "langevin": a population of langevin.samples chunks, uniform in the box; langevin.iterations steps
///   a <- clip(a - clip(s_i (0.5 dE/da + noise_scale n), +-delta_clip)), n ~ N(0, I), with the step size
///   s_i decaying polynomially from step_size_init to step_size_final (power step_size_power); dE/da is
///   the energy network's input gradient (ActionGradients). Result: the lowest-energy member.
/// With seed_from_base (IBC+Diffusion), the initial population of either is instead the base policy's
/// predicted chunk (its first H steps, PredictChunkFrom on the same window) plus N(0, base_noise_scale^2)
/// noise, clipped; the base is reset with the episode seed too.
///
/// Flat parameters (TrainableModel): [encoder; energy], tensors "encoder.<i>.<name>", "energy.<i>.<name>".
/// Checkpoint (learning/learned_policy.h): metadata, /networks/encoder, /networks/energy,
/// /normalizers/{proprio, state, action}; with seed_from_base the base's checkpoint lives in <dir>/base/
/// (learning/base_policy.h; `train --policy ibc --base D` turns seed_from_base on). Loading rebuilds the
/// policy from the directory alone; for the same Reset seed it acts bit-identically to the saved one.
/// Not thread-safe (one policy per thread: it keeps workspaces and its Rng).

#include <deque>
#include <memory>
#include <string>

#include "core/dataset.h"
#include "core/limits.h"
#include "core/nn/sequential.h"
#include "core/rng.h"
#include "learning/learned_policy.h"
#include "perception/encoders.h"

namespace difftop {

/// IBC's derivative-free optimizer (defaults of the IBC paper).
struct IbcDfoConfig {
  int samples = 16384;
  int iterations = 3;
  double noise_scale = 0.33;
  double noise_shrink = 0.5;

  template <class A>
  void Serialize(A* a) {
    a->Visit("samples", &samples, Constraint::Range(1, limits::kMaxSamples));
    a->Visit("iterations", &iterations, Constraint::Range(0, 1000));
    a->Visit("noise_scale", &noise_scale, Constraint::Range(0.0, 10.0));
    a->Visit("noise_shrink", &noise_shrink, Constraint::Range(0.0, 1.0));
  }
};

/// Langevin MCMC on the energy (defaults of the IBC paper: 100 steps, step size 0.1 -> 1e-5).
struct IbcLangevinConfig {
  int samples = 512;
  int iterations = 100;
  double step_size_init = 0.1;
  double step_size_final = 1e-5;
  double step_size_power = 2.0;
  double noise_scale = 1.0;
  double delta_clip = 0.1;

  template <class A>
  void Serialize(A* a) {
    a->Visit("samples", &samples, Constraint::Range(1, limits::kMaxSamples));
    a->Visit("iterations", &iterations, Constraint::Range(0, 100000));
    a->Visit("step_size_init", &step_size_init, Constraint::Range(0.0, 10.0));
    a->Visit("step_size_final", &step_size_final, Constraint::Range(0.0, 10.0));
    a->Visit("step_size_power", &step_size_power, Constraint::Range(0.0, 10.0));
    a->Visit("noise_scale", &noise_scale, Constraint::Range(0.0, 10.0));
    a->Visit("delta_clip", &delta_clip, Constraint::Range(0.0, 2.0));
  }
};

/// IBC's optimizer: AdamW (lr 1e-3), cosine schedule; steps and batch sized for minutes on one core.
TrainConfig IbcTrainDefaults();

/// IBC's test-time optimizer (see the file comment).
enum class IbcInference { kDfo, kLangevin };
DIFFTOP_ENUM_NAMES(IbcInference, {IbcInference::kDfo, "dfo"}, {IbcInference::kLangevin, "langevin"})

struct IbcConfig {
  EncoderConfig encoder;
  nn::MlpConfig energy;
  int n_obs = 2;
  int horizon = 1;
  int n_action_steps = 1;
  /// Normalizer of proprio / state: "mean_std", "min_max" or "identity".
  nn::Normalizer::Kind obs_normalizer = nn::Normalizer::Kind::kMeanStd;
  int num_counter_examples = 256;
  double temperature = 1.0;
  IbcInference inference = IbcInference::kDfo;
  IbcDfoConfig dfo;
  IbcLangevinConfig langevin;
  /// IBC+X: centre the initial population on a frozen base policy's chunk (TrainRequest::base_dir).
  bool seed_from_base = false;
  double base_noise_scale = 0.1;
  TrainConfig train = IbcTrainDefaults();

  template <class A>
  void Serialize(A* a) {
    a->Visit("encoder", &encoder);
    a->Visit("energy", &energy);
    a->Visit("n_obs", &n_obs, Constraint::Range(1, 64));
    a->Visit("horizon", &horizon, Constraint::Range(1, 256));
    a->Visit("n_action_steps", &n_action_steps, Constraint::Range(1, 256));
    a->Visit("obs_normalizer", &obs_normalizer);
    a->Visit("num_counter_examples", &num_counter_examples, Constraint::Range(1, limits::kMaxSamples));
    a->Visit("temperature", &temperature, Constraint::Range(1e-6, 1e6));
    a->Visit("inference", &inference);
    a->Visit("dfo", &dfo);
    a->Visit("langevin", &langevin);
    a->Visit("seed_from_base", &seed_from_base);
    a->Visit("base_noise_scale", &base_noise_scale, Constraint::Range(0.0, 10.0));
    a->Visit("train", &train);
    a->Require(n_action_steps <= horizon, "n_action_steps (" + std::to_string(n_action_steps) +
                                              ") must not exceed horizon (" + std::to_string(horizon) + ")");
  }
};

/// The dataset options IBC trains with: the mode, config's cameras, n_obs, horizon, and the split of
/// config.train (val_fraction, seed).
DemoDatasetOptions IbcDatasetOptions(const IbcConfig& config, const std::string& obs_mode);

class IbcPolicy final : public LearnedPolicy {
 public:
  using Config = IbcConfig;
  static constexpr char kKind[] = "ibc";
  /// The dataset IBC trains with: the mode, config's cameras, n_obs, horizon, and the split of
  /// config.train (val_fraction, seed).
  static DemoDatasetOptions DatasetOptions(const IbcConfig& config, const std::string& obs_mode,
                                           const ChunkedPolicy* base = nullptr);
  /// IBC+X: trained on a frozen base (seed_from_base), whose chunk centres the population.
  static bool UsesBase(const IbcConfig& config) { return config.seed_from_base; }
  /// `train --policy ibc --base D` turns seed_from_base on.
  static std::string AdoptBase(IbcConfig* config);
  /// "" when `base` predicts at least config.horizon actions.
  static std::string BaseMismatch(const IbcConfig& config, const ChunkedPolicy& base);

  /// Networks initialized from Rng(config.train.seed); metadata gives the observation mode, dims and
  /// action_dim. `base` is required iff config.seed_from_base, and must have this policy's observation
  /// mode, action_dim and at least its horizon (std::invalid_argument otherwise).
  IbcPolicy(const IbcConfig& config, PolicyMetadata metadata, BasePolicy base = {});

  // TrainableModel
  double Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) override;

  /// Energies (N values) of the candidate chunks `actions` ((H na) x N, normalized) for one raw window
  /// (obs.batch_size == 1).
  Eigen::VectorXf Energies(const ObsBatch& obs, const Eigen::MatrixXf& actions);
  /// dE/da ((H na) x N) at the candidates, for one raw window (Langevin's gradient).
  Eigen::MatrixXf ActionGradients(const ObsBatch& obs, const Eigen::MatrixXf& actions);
  /// The optimized chunk ((H na) x 1) for one raw window by config().inference, drawing from *rng; the
  /// initial population around `center` ((H na) x 1) when it is given, uniform otherwise.
  Eigen::VectorXf Optimize(const ObsBatch& obs, Rng* rng, const Eigen::VectorXf* center = nullptr);

  const IbcConfig& config() const { return config_; }
  const Encoder<float>& encoder() const { return *encoder_; }
  const nn::Sequential<float>& energy() const { return energy_; }

 protected:
  Eigen::MatrixXf PredictChunk(const std::deque<Observation>& history) override;
  void OnEpisodeStart(uint64_t seed) override { rng_ = Rng(seed); }

 private:
  // z_ = encoder(normalize(obs)) for a window batch.
  void Encode(const ObsBatch& obs, const nn::ForwardContext& ctx);
  // Energies of candidates for column 0 of z_ (in energy_ws_; the first layer shares z_ over them).
  const Eigen::MatrixXf& CandidateEnergies(const Eigen::MatrixXf& actions);
  Eigen::MatrixXf InitialPopulation(int n, Rng* rng, const Eigen::VectorXf* center) const;
  Eigen::VectorXf Dfo(Rng* rng, const Eigen::VectorXf* center);
  Eigen::VectorXf Langevin(Rng* rng, const Eigen::VectorXf* center);

  IbcConfig config_;
  std::unique_ptr<Encoder<float>> encoder_;
  nn::Sequential<float> energy_;
  Rng rng_;
  // Workspaces (per call; reused).
  Encoder<float>::Workspace enc_ws_;
  nn::Sequential<float>::Workspace energy_ws_;
  ObsBatch obs_, chunk_obs_;
  Eigen::MatrixXf z_, dz_, input_, dinput_, dy_;
  nn::Vector<float> grad_encoder_, grad_energy_;
};

}  // namespace difftop
