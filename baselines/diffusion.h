#pragma once
/// Diffusion Policy (Chi et al., RSS 2023): a denoising diffusion model over a chunk of H actions,
/// conditioned on the encoded window of n_obs observations, trained end to end (encoder and denoiser)
/// with DDPM's noise-prediction loss and sampled at test time with DDIM.
///
///   auto config = LoadYamlFile<DiffusionConfig>("baselines/configs/diffusion.yaml", "diffusion");
///   DemoDataset data("demos.h5", DiffusionPolicy::DatasetOptions(config, "state"));
///   DiffusionPolicy policy(config, MakePolicyMetadata("diffusion", "", "state", data, task_name, task_yaml));
///   policy.Train(data, run_options);           // RunTraining (EMA weights) + checkpoint
///   std::unique_ptr<LearnedPolicy> same = Policies().Load(run_options.out_dir);   // apps/policies.h
///   same->Reset(seed);  Eigen::VectorXf a = same->Act(obs);   // samples a chunk every n_action_steps
///
/// Model. cond = z = encoder(normalize(window)) (perception/encoders.h; latent_dim rows), the denoiser
/// eps_hat = f(x_t, t, z) (baselines/denoisers.h: FiLM MLP or temporal U-Net), and the DDPM schedule of
/// baselines/diffusion_schedule.h (default 100 steps, squaredcos_cap_v2, epsilon prediction).
/// Chunks are (H na) rows, rows k na .. k na + na - 1 = action k (DemoBatch::actions' layout), in the
/// normalized action space [-1, 1] (the action normalizer is the identity, core/dataset.h). The chunk
/// starts at the current step (as every difftop policy's: core/dataset.h); Diffusion Policy's reference
/// predicts from n_obs - 1 steps back and executes from index n_obs - 1, which runs the same actions.
///
/// Training (Loss): per sample a timestep t ~ U{0 .. T - 1} and noise eps ~ N(0, I) ((H na) values),
/// x_t = sqrt(ab_t) a + sqrt(1 - ab_t) eps, loss = mean over the batch and the H na entries of
/// (f(x_t, t, z) - target)^2, target = eps ("epsilon") or a ("sample"); padded steps (the episode's last
/// action repeated) included, as in Diffusion Policy. In training (ctx.rng given: the trainer's
/// augmentation stream) t and eps are drawn from ctx.rng; in evaluation (no ctx.rng: validation loss)
/// from an Rng seeded by the sample's (episode, step), so the validation loss is a fixed function of the
/// weights. The weights used to act are the EMA of the training weights (TrainConfig::use_ema, default
/// true here; EMA schedule of Diffusion Policy's EMAModel, core/nn/optim.h).
///
/// Sampling (PredictChunk / Sample): x ~ N(0, I), then num_inference_steps DDIM steps (eta = 0 by default:
/// deterministic given x), each x0_hat clipped to [-1, 1]; the result is the chunk. Noise comes from the
/// policy's Rng, seeded by Reset(seed) (Rng(seed)): an episode is a pure function of the checkpoint, the
/// seed and the observations. Sample() takes the Rng explicitly.
///
/// Flat parameters (TrainableModel): [encoder; denoiser], tensors "encoder.<i>.<name>" and
/// "denoiser.<module>.<i>.<name>".
/// Checkpoint (learning/learned_policy.h): metadata, /networks/encoder, /networks/denoiser,
/// /normalizers/{proprio, state, action}. Loading rebuilds the policy from the directory alone; for the
/// same Reset seed it acts bit-identically to the saved one.
///
/// Serves as a base policy (learning/base_policy.h: Residual+Diffusion, DiffTOP+Diffusion,
/// IBC+Diffusion) through ChunkedPolicy::PredictChunkFrom, which draws from the same Rng.
/// Not thread-safe (one policy per thread: it keeps workspaces and its Rng).

#include <deque>
#include <memory>
#include <string>

#include "baselines/denoisers.h"
#include "baselines/diffusion_schedule.h"
#include "core/dataset.h"
#include "core/limits.h"
#include "core/rng.h"
#include "learning/learned_policy.h"
#include "perception/encoders.h"

namespace difftop {

/// Diffusion Policy's optimizer and EMA: AdamW (betas 0.95 / 0.999, weight decay 1e-6), cosine schedule
/// with 500 warm-up steps, EMA on; 20000 steps of batch 64 (minutes on one core) with lr 1e-3, ten times
/// the reference's 1e-4, which trains for far more epochs (lift_cube state, 100 demos: lr 1e-4 and 3000
/// steps gave 0/50 successes, lr 1e-3 and 6000 steps 5/50, lr 1e-3 and 20000 steps 44/50). The default
/// is now 3e-3, chosen on validation seeds (docs/protocol.md rule 1; tasks/suites/tune_diffusion_lr.yaml).
TrainConfig DiffusionTrainDefaults();

struct DiffusionConfig {
  EncoderConfig encoder;
  DenoiserConfig denoiser;
  NoiseScheduleConfig noise;
  int n_obs = 2;
  int horizon = 16;
  int n_action_steps = 8;
  /// Normalizer of proprio / state: "mean_std", "min_max" or "identity".
  nn::Normalizer::Kind obs_normalizer = nn::Normalizer::Kind::kMeanStd;
  /// DDIM steps at test time (1 .. noise.num_train_timesteps) and DDIM's eta (0: deterministic).
  int num_inference_steps = 10;
  double eta = 0.0;
  TrainConfig train = DiffusionTrainDefaults();

  template <class A>
  void Serialize(A* a) {
    a->Visit("encoder", &encoder);
    a->Visit("denoiser", &denoiser);
    a->Visit("noise", &noise);
    a->Visit("n_obs", &n_obs, Constraint::Range(1, 64));
    a->Visit("horizon", &horizon, Constraint::Range(1, 256));
    a->Visit("n_action_steps", &n_action_steps, Constraint::Range(1, 256));
    a->Visit("obs_normalizer", &obs_normalizer);
    a->Visit("num_inference_steps", &num_inference_steps, Constraint::Range(1, 10000));
    a->Visit("eta", &eta, Constraint::Range(0.0, 1.0));
    a->Visit("train", &train);
    a->Require(n_action_steps <= horizon, "n_action_steps (" + std::to_string(n_action_steps) +
                                              ") must not exceed horizon (" + std::to_string(horizon) + ")");
    a->Require(num_inference_steps <= noise.num_train_timesteps,
               "num_inference_steps (" + std::to_string(num_inference_steps) + ") must not exceed " +
                   "noise.num_train_timesteps (" + std::to_string(noise.num_train_timesteps) + ")");
  }
};

class DiffusionPolicy final : public LearnedPolicy {
 public:
  using Config = DiffusionConfig;
  static constexpr char kKind[] = "diffusion";
  /// The dataset Diffusion Policy trains with: the mode, config's cameras, n_obs, horizon, and the split
  /// of config.train (val_fraction, seed).
  static DemoDatasetOptions DatasetOptions(const DiffusionConfig& config, const std::string& obs_mode,
                                           const ChunkedPolicy* base = nullptr);

  /// Networks initialized from Rng(config.train.seed); metadata gives the observation mode, dims and
  /// action_dim (its policy_kind and policy_config_yaml are set here). Throws ConfigError when the
  /// denoiser does not fit the horizon (unet), std::invalid_argument for an invalid config or a
  /// non-positive action_dim. Diffusion takes no base.
  DiffusionPolicy(const DiffusionConfig& config, PolicyMetadata metadata, BasePolicy base = {});

  // TrainableModel
  double Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) override;

  /// DDIM samples for a batch of raw (unnormalized) windows: (H na) x B chunks (in [-1, 1] when
  /// noise.clip_sample: the last step returns the clipped x0_hat), drawing the initial noise (and eta's) from
  /// *rng, with num_inference_steps steps (0: the config's).
  Eigen::MatrixXf Sample(const ObsBatch& obs, Rng* rng, int num_inference_steps = 0);

  const DiffusionConfig& config() const { return config_; }
  const Encoder<float>& encoder() const { return *encoder_; }
  const Denoiser<float>& denoiser() const { return *denoiser_; }
  const NoiseSchedule& schedule() const { return schedule_; }

 protected:
  Eigen::MatrixXf PredictChunk(const std::deque<Observation>& history) override;
  void OnEpisodeStart(uint64_t seed) override { rng_ = Rng(seed); }

 private:
  // z_ = encoder(normalize(obs)).
  void Encode(const ObsBatch& obs, const nn::ForwardContext& ctx);

  DiffusionConfig config_;
  NoiseSchedule schedule_;
  std::unique_ptr<Encoder<float>> encoder_;
  std::unique_ptr<Denoiser<float>> denoiser_;
  Rng rng_;
  // Workspaces (per call; reused).
  Encoder<float>::Workspace enc_ws_;
  Denoiser<float>::Workspace den_ws_;
  ObsBatch obs_, chunk_obs_;
  Eigen::MatrixXf z_, dz_, eps_, xt_, dy_, x_;
  std::vector<int> timesteps_;
  nn::Vector<float> grad_encoder_, grad_denoiser_;
};

}  // namespace difftop
