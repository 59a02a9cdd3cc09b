#pragma once
/// Optimization on flat parameter vectors: Adam / AdamW with global gradient-norm clipping, learning-rate
/// schedules, and an exponential moving average (EMA) of the weights.
///
///   AdamConfig cfg = LoadYamlFile<AdamConfig>("train.yaml", "optimizer");
///   Adam<float> adam(net.num_parameters(), cfg);
///   for (...) {
///     grad.setZero();
///     ... net.Backward(dL_dy, &ws, nullptr, &grad);
///     adam.Step(grad, net.mutable_parameters());      // clips (if configured), schedules, updates
///     ema.Update(net.parameters());
///   }
///
/// Optimizer state (moments, step) is plain data for checkpoints (core/checkpoint.h).
///
/// Threads: Adam::Step and Ema::Update run over fixed blocks of the flat vector on ComputeThreads()
/// threads (core/parallel.h); the results are bit-identical for any thread count.

#include <cstdint>
#include <string>
#include <vector>

#include "core/limits.h"
#include "core/nn/layer.h"
#include "core/yaml_io.h"

namespace difftop::nn {

/// Learning-rate schedule: multiplier(step) * lr, step = number of updates already applied.
///  - constant: 1 (after an optional linear warm-up).
///  - cosine: linear warm-up from 0 over warmup_steps (step / warmup_steps), then
///    min_lr_ratio + (1 - min_lr_ratio) * 0.5 * (1 + cos(pi * progress)),
///    progress = (step - warmup_steps) / (total_steps - warmup_steps), clamped to [0, 1]; with
///    min_lr_ratio = 0 this is diffusers' get_cosine_schedule_with_warmup (used by Diffusion Policy).
enum class LrScheduleKind { kConstant, kCosine };
DIFFTOP_ENUM_NAMES(LrScheduleKind, {LrScheduleKind::kConstant, "constant"}, {LrScheduleKind::kCosine, "cosine"})

struct LrScheduleConfig {
  LrScheduleKind kind = LrScheduleKind::kConstant;
  int64_t warmup_steps = 0;
  /// Steps over which the cosine decays (required > warmup_steps for "cosine").
  int64_t total_steps = 0;
  double min_lr_ratio = 0.0;

  template <class Archive>
  void Serialize(Archive* a) {
    a->Visit("kind", &kind);
    a->Visit("warmup_steps", &warmup_steps, Constraint::Range(0, limits::kMaxTrainSteps));
    a->Visit("total_steps", &total_steps, Constraint::Range(0, limits::kMaxTrainSteps));
    a->Visit("min_lr_ratio", &min_lr_ratio, Constraint::Range(0.0, 1.0));
    a->Require(kind != LrScheduleKind::kCosine || total_steps > warmup_steps,
               "a cosine schedule needs total_steps > warmup_steps (got total_steps = " +
                   std::to_string(total_steps) + ", warmup_steps = " + std::to_string(warmup_steps) + ")");
  }
};

/// The multiplier of the base learning rate at `step` (see LrScheduleConfig); std::invalid_argument for a
/// kind outside the enum.
double LrMultiplier(const LrScheduleConfig& schedule, int64_t step);

/// kAdam ("adam"): L2 weight decay added to the gradient (torch.optim.Adam); kAdamW ("adamw"): decoupled
/// weight decay, theta *= 1 - lr * weight_decay before the Adam step (Loshchilov & Hutter;
/// torch.optim.AdamW).
enum class OptimizerKind { kAdam, kAdamW };
DIFFTOP_ENUM_NAMES(OptimizerKind, {OptimizerKind::kAdam, "adam"}, {OptimizerKind::kAdamW, "adamw"})

struct AdamConfig {
  OptimizerKind kind = OptimizerKind::kAdam;
  double lr = 1e-3;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
  double weight_decay = 0.0;
  /// Global L2 norm limit for the gradient (torch.nn.utils.clip_grad_norm_); 0 = no clipping.
  double grad_clip_norm = 0.0;
  LrScheduleConfig schedule;

  template <class Archive>
  void Serialize(Archive* a) {
    a->Visit("kind", &kind);
    a->Visit("lr", &lr, Constraint::Positive());
    a->Visit("beta1", &beta1, Constraint::Range(0.0, 0.999999));
    a->Visit("beta2", &beta2, Constraint::Range(0.0, 0.999999999));
    a->Visit("eps", &eps, Constraint::Positive());
    a->Visit("weight_decay", &weight_decay, Constraint::NonNegative());
    a->Visit("grad_clip_norm", &grad_clip_norm, Constraint::NonNegative());
    a->Visit("schedule", &schedule);
  }
};

/// Scales `grad` so that its L2 norm is at most max_norm (factor max_norm / (norm + 1e-6), as torch);
/// returns the norm before clipping. max_norm <= 0 only measures.
template <class T>
double ClipGradNorm(double max_norm, Vector<T>* grad);

/// What one Adam step did.
struct AdamStepInfo {
  double grad_norm = 0.0;  // before clipping
  double lr = 0.0;         // the learning rate used
};

template <class T>
class Adam {
 public:
  /// Throws std::invalid_argument ("Adam: invalid config: <field> ...") for a config that breaks its
  /// Serialize() constraints.
  Adam(Index num_parameters, const AdamConfig& config);

  /// One update of *params with `grad` (same size; the gradient is copied, clipped and used).
  /// Bias-corrected as in Kingma & Ba: theta -= lr_t * m_hat / (sqrt(v_hat) + eps).
  AdamStepInfo Step(const Vector<T>& grad, Vector<T>* params);

  const AdamConfig& config() const { return config_; }
  /// Updates applied so far.
  int64_t step() const { return step_; }
  /// The learning rate the next Step will use.
  double current_lr() const { return config_.lr * LrMultiplier(config_.schedule, step_); }
  const Vector<T>& first_moment() const { return m_; }
  const Vector<T>& second_moment() const { return v_; }
  /// Restores the state (e.g. from a checkpoint); throws std::invalid_argument on a size mismatch.
  void SetState(int64_t step, const Vector<T>& first_moment, const Vector<T>& second_moment);

 private:
  AdamConfig config_;
  int64_t step_ = 0;
  Vector<T> m_, v_, g_;           // g_: the clipped / decayed gradient, formed block by block
  std::vector<double> partials_;  // the norm's per-block sums
};

/// EMA of weights as in Diffusion Policy's EMAModel:
///   decay(step) = 0 if step <= 0, else clamp(1 - (1 + step / inv_gamma)^-power, min_decay, max_decay),
///   with step = optimization_step - update_after_step - 1; without warm-up, decay = max_decay.
///   ema = decay * ema + (1 - decay) * params; optimization_step += 1.
struct EmaConfig {
  bool warmup = true;
  double max_decay = 0.9999;
  double min_decay = 0.0;
  double inv_gamma = 1.0;
  double power = 0.75;
  int64_t update_after_step = 0;

  template <class Archive>
  void Serialize(Archive* a) {
    a->Visit("warmup", &warmup);
    a->Visit("max_decay", &max_decay, Constraint::Range(0.0, 1.0));
    a->Visit("min_decay", &min_decay, Constraint::Range(0.0, 1.0));
    a->Visit("inv_gamma", &inv_gamma, Constraint::Positive());
    a->Visit("power", &power, Constraint::Positive());
    a->Visit("update_after_step", &update_after_step, Constraint::NonNegative());
    a->Require(min_decay <= max_decay, "min_decay must not exceed max_decay");
  }
};

template <class T>
class Ema {
 public:
  /// Throws std::invalid_argument ("Ema: invalid config: ...") for a config that breaks its constraints.
  Ema(const Vector<T>& initial, const EmaConfig& config);
  /// The decay the next Update will use.
  double decay() const;
  void Update(const Vector<T>& params);
  const Vector<T>& weights() const { return weights_; }
  int64_t optimization_step() const { return step_; }
  /// Restores the state (checkpoints); throws std::invalid_argument on a size mismatch.
  void SetState(int64_t optimization_step, const Vector<T>& weights);
  const EmaConfig& config() const { return config_; }

 private:
  EmaConfig config_;
  Vector<T> weights_;
  int64_t step_ = 0;
};

extern template class Adam<float>;
extern template class Adam<double>;
extern template class Ema<float>;
extern template class Ema<double>;

}  // namespace difftop::nn
