#pragma once
/// DiffTOP: a policy whose action chunk is the solution of a trajectory optimization over a learned
/// latent model, trained end to end through the solver (docs/method.md).
///
///   z_0 = h(o)                     the shared encoders (perception/encoders.h): [features; proprio]
///   A*  = argmin_{A in [-1,1]^(H na)}  1/2 ||R(A; theta, z_0, c)||^2     (policy/trajectory_problem.h)
///   solved with Ceres LM from A_init (policy/trajectory_optimizer.h), A_init from `init`:
///     base      the first H actions of a frozen base policy's chunk ("DiffTOP+BC", "DiffTOP+Diffusion")
///     zero      A_init = 0                        (the paper's initialization ablation)
///     gaussian  A_init ~ N(0, init_std^2), clipped (the paper's initialization ablation)
///   c: the CVAE latent (cvae_dim > 0): posterior q(c | features(o), A_expert) in training, a sample
///   of the prior N(0, I) (or its mean, test_latent: zero) at test time.
///
/// Training loss per sample (mean over the batch):
///   w_bc  * mean_{k,i} (A*_{k,i} - A^expert_{k,i})^2          gradient through the solver (backward mode)
/// + w_dyn * sum_{k < dyn_steps} dyn_discount^k ||zhat_{k+1} - stopgrad(h(o_{t+k+1}))||^2 / nz,
///           zhat_0 = z_0, zhat_{k+1} = dynamics(zhat_k, a^expert_k)  (latent consistency, real steps only)
/// + w_kl  * KL(q(c | .) || N(0, I))
/// The base policy is frozen; its chunks for the training windows are computed once and cached. The
/// encoder, the latent dynamics, the cost and the posterior train jointly (dL/dz_0 from the solver
/// reaches the encoder). Problems of a batch are solved on `threads` threads (0: the process's compute
/// threads) with results bit-identical to serial: the per-problem gradients are summed in problem order.
///
/// Flat parameters (TrainableModel): [encoder; dynamics; cost; posterior] ("encoder.*", "dynamics.*",
/// "cost.*", "posterior.*"; the scalar_chunk form keeps its scorer in "cost").
///
/// Checkpoint directory: checkpoint.h5 (metadata, /networks/{encoder, dynamics, cost, posterior},
/// /normalizers), config.yaml, task.yaml, train_log.jsonl and, with init: base, base/ (a copy of the
/// base policy's checkpoint directory, so the directory is self-contained).
///
/// Numerical failure of a solve (non-finite residual, failed factorization) falls back to A_init: the
/// episode goes on with the initializer's actions, and stats().numerical_failures counts it. In
/// training, such samples contribute no solver gradient and are counted in the log's failure rate.
///
/// Not thread-safe (one policy per thread); Act is a pure function of the weights, the Reset seed and
/// the observations (the prior sample and the gaussian initialization draw from Rng(seed)).

#include <deque>
#include <map>
#include <memory>
#include <string>

#include "core/dataset.h"
#include "core/limits.h"
#include "core/nn/sequential.h"
#include "learning/learned_policy.h"
#include "perception/encoders.h"
#include "policy/trajectory_optimizer.h"
#include "policy/trajectory_problem.h"

namespace difftop {

/// Defaults: those of policy/configs/difftop.yaml (a test checks that they agree), so a config file may
/// hold only the keys it changes (e.g. policy/configs/difftop_zero_init.yaml).
/// Where the solver starts: a frozen base policy's chunk ("DiffTOP+X"), or the paper's initialization
/// ablation (zero, or N(0, init_std^2) clipped to the box).
enum class DiffTopInit { kBase, kZero, kGaussian };
DIFFTOP_ENUM_NAMES(DiffTopInit, {DiffTopInit::kBase, "base"}, {DiffTopInit::kZero, "zero"},
                   {DiffTopInit::kGaussian, "gaussian"})

/// The CVAE latent at test time: a sample of the prior N(0, I), or its mean.
enum class TestLatent { kSample, kZero };
DIFFTOP_ENUM_NAMES(TestLatent, {TestLatent::kSample, "sample"}, {TestLatent::kZero, "zero"})

struct DiffTopConfig {
  EncoderConfig encoder;
  /// latent_dim and action_dim are set from the encoder and the task; `horizon` is the chunk length H.
  LatentModelConfig model = [] {
    LatentModelConfig m;
    m.horizon = 8;
    m.cost.hidden_dims = {128};
    m.magnitude_weight = 1.0;
    m.magnitude_reference = MagnitudeReference::kInit;
    m.cost_init_scale = 0.01;
    return m;
  }();
  int n_obs = 2;
  int n_action_steps = 4;
  DiffTopInit init = DiffTopInit::kBase;
  double init_std = 1.0;
  SolverConfig solver;
  BackwardConfig backward = [] {
    BackwardConfig b;
    b.implicit_damping = 1e-3;
    return b;
  }();
  /// q(c | features, A_expert) -> [mu; log var] (used when model.cvae_dim > 0).
  nn::MlpConfig posterior{{256, 256}, nn::Activation::kReLU, false, nn::Activation::kIdentity, 0.0};
  TestLatent test_latent = TestLatent::kSample;
  double w_bc = 1.0;
  double w_dyn = 1.0;
  double w_kl = 1e-3;
  double dyn_discount = 0.9;
  /// Latent-consistency steps k = 1 .. dyn_steps (0: all H); fewer steps bound the cost of encoding the
  /// targets h(o_{t+k}) (image encoders).
  int dyn_steps = 3;
  /// Threads solving the problems of a batch: 0 = the process's compute threads (--threads; core/parallel.h),
  /// n >= 1 = exactly n. Results are bit-identical for any number.
  int threads = 0;
  nn::Normalizer::Kind obs_normalizer = nn::Normalizer::Kind::kMeanStd;
  TrainConfig train = [] {
    TrainConfig t;
    t.steps = 1000;
    t.optimizer.kind = nn::OptimizerKind::kAdamW;
    t.optimizer.weight_decay = 1e-6;
    t.optimizer.grad_clip_norm = 10.0;
    t.optimizer.schedule.kind = nn::LrScheduleKind::kCosine;
    t.optimizer.schedule.warmup_steps = 50;
    t.optimizer.schedule.total_steps = 1000;
    t.log_every = 25;
    t.val_every = 250;
    return t;
  }();

  template <class A>
  void Serialize(A* a) {
    a->Visit("encoder", &encoder);
    a->Visit("model", &model);
    a->Visit("n_obs", &n_obs, Constraint::Range(1, 64));
    a->Visit("n_action_steps", &n_action_steps, Constraint::Range(1, 256));
    a->Visit("init", &init);
    a->Visit("init_std", &init_std, Constraint::Positive());
    a->Visit("solver", &solver);
    a->Visit("backward", &backward);
    a->Visit("posterior", &posterior);
    a->Visit("test_latent", &test_latent);
    a->Visit("w_bc", &w_bc, Constraint::NonNegative());
    a->Visit("w_dyn", &w_dyn, Constraint::NonNegative());
    a->Visit("w_kl", &w_kl, Constraint::NonNegative());
    a->Visit("dyn_discount", &dyn_discount, Constraint::Range(0.0, 1.0));
    a->Visit("dyn_steps", &dyn_steps, Constraint::Range(0, 256));
    a->Visit("threads", &threads, Constraint::Range(0, 64));
    a->Visit("obs_normalizer", &obs_normalizer);
    a->Visit("train", &train);
    a->Require(n_action_steps <= model.horizon, "n_action_steps (" + std::to_string(n_action_steps) +
                                                    ") must not exceed model.horizon (" +
                                                    std::to_string(model.horizon) + ")");
    a->Require(model.form == CostForm::kVector || w_dyn == 0.0,
               "the scalar_chunk form has no dynamics model: set w_dyn: 0");
  }
};

class DiffTopPolicy final : public LearnedPolicy {
 public:
  using Config = DiffTopConfig;
  static constexpr char kKind[] = "difftop";
  /// The dataset DiffTOP trains with: the mode, config's cameras, n_obs, horizon model.horizon, the split
  /// of config.train (next observations are filled when w_dyn > 0).
  static DemoDatasetOptions DatasetOptions(const DiffTopConfig& config, const std::string& obs_mode,
                                           const ChunkedPolicy* base = nullptr);
  /// init: base ("DiffTOP+X") trains on a frozen base policy X.
  static bool UsesBase(const DiffTopConfig& config) { return config.init == DiffTopInit::kBase; }
  /// --base with init: zero or gaussian is an error (the config chose to start without a base).
  static std::string AdoptBase(DiffTopConfig* config);
  /// "" when `base` predicts at least model.horizon actions.
  static std::string BaseMismatch(const DiffTopConfig& config, const ChunkedPolicy& base);

  /// Networks initialized from Rng(config.train.seed). `base` is required when config.init is base (its
  /// horizon must be at least config.model.horizon, its mode and action_dim the policy's), and dropped
  /// otherwise.
  DiffTopPolicy(const DiffTopConfig& config, PolicyMetadata metadata, BasePolicy base = {});
  ~DiffTopPolicy() override;

  // Policy
  PolicyStats stats() const override { return stats_; }

  // TrainableModel
  bool needs_next_obs() const override { return config_.w_dyn > 0.0; }
  double Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) override;
  /// bc, dyn, kl (unweighted) and failures (fraction of the batch whose solve fell back to A_init).
  std::map<std::string, double> LastLossTerms() const override { return last_terms_; }

  /// The resolved config (model.latent_dim and model.action_dim set from the encoder and the task).
  const DiffTopConfig& config() const { return config_; }
  const LatentModel<float>& model() const { return *model_; }
  /// Solver failures over all training losses so far (samples that fell back to A_init).
  int64_t training_failures() const { return training_failures_; }
  /// The initial chunks for a batch ((H na) x B): base chunks (cached by sample when `samples` is given),
  /// zero, or gaussian draws from `rng`.
  Eigen::MatrixXf InitialChunks(const ObsBatch& raw, const std::vector<SampleIndex>* samples, Rng* rng);

 protected:
  Eigen::MatrixXf PredictChunk(const std::deque<Observation>& history) override;
  void OnEpisodeStart(uint64_t seed) override;
  /// Caches the base's chunks of the training samples (init: base).
  void PrepareTraining(const DemoDataset& data) override;

 private:
  int nz() const { return encoder_->latent_dim(); }
  int nc() const { return config_.model.cvae_dim; }
  int chunk_size() const { return config_.model.horizon * action_dim(); }

  // The steps of Loss (see the file comment); they share the scratch `work_`.
  struct LossWork;
  void EncodeBatch(const DemoBatch& batch, const nn::ForwardContext& ctx);
  double SamplePosterior(const Eigen::MatrixXf& A_expert, const nn::ForwardContext& ctx, Rng* rng);
  double SolveBatch(const Eigen::MatrixXf& A0, const Eigen::MatrixXf& A_expert, bool want_grad);
  double LatentConsistency(const DemoBatch& batch, const nn::ForwardContext& ctx);
  void BackwardLatentConsistency(nn::Vector<float>* g_model);
  void BackwardPosterior(const Eigen::MatrixXf& dC, nn::Vector<float>* g_post);

  DiffTopConfig config_;
  std::unique_ptr<Encoder<float>> encoder_;
  std::unique_ptr<LatentModel<float>> model_;
  nn::Sequential<float> posterior_;  // empty when cvae_dim = 0
  std::unique_ptr<TrajectoryOptimizer<float>> optimizer_;        // Act
  std::unique_ptr<BatchTrajectoryOptimizer<float>> batch_opt_;  // Loss
  BaseChunkCache base_cache_;  // the base's chunks of the training samples (Train fills it)
  Rng rng_{0};
  PolicyStats stats_;
  int64_t training_failures_ = 0;
  std::map<std::string, double> last_terms_;
  std::unique_ptr<LossWork> work_;
  // Workspaces.
  Encoder<float>::Workspace enc_ws_, target_ws_;
  nn::Sequential<float>::Workspace post_ws_;
  std::vector<nn::Sequential<float>::Workspace> dyn_ws_;
  ObsBatch obs_, next_obs_, window_;
};

}  // namespace difftop
