#pragma once
/// The DDPM noise schedule and the DDIM sampler of Diffusion Policy (Chi et al. 2023), as diffusers'
/// DDPMScheduler / DDIMScheduler compute them with the reference configuration (num_train_timesteps 100,
/// beta_schedule "squaredcos_cap_v2", clip_sample true, set_alpha_to_one true, steps_offset 0).
///
///   NoiseSchedule schedule(config.noise);            // betas and cumulative alphas, once
///   x_t = schedule.AddNoise(x0, eps, t);             // training: sqrt(ab_t) x0 + sqrt(1 - ab_t) eps
///   for (int t : schedule.DdimTimesteps(10)) {       // 90, 80, .., 0 for 100 train steps
///     out = denoiser(x, t, cond);
///     schedule.DdimStep(t, 10, /*eta=*/0.0, out, &x, &rng);
///   }
///
/// Schedules (beta_t for t = 0 .. T - 1, then alpha_bar_t = prod_{s <= t} (1 - beta_s)):
///  - "squaredcos_cap_v2" (Nichol & Dhariwal's cosine schedule): beta_t = min(1 - f((t + 1) / T) / f(t / T),
///    0.999), f(u) = cos((u + 0.008) / 1.008 * pi / 2)^2.
///  - "linear": beta_t evenly spaced from beta_start to beta_end (DDPM's 1e-4 .. 0.02).
/// Values are computed in double (diffusers uses float32; the two agree to ~1e-7).
///
/// DDIM (Song et al. 2021, eq. 12) with n inference steps: timesteps t_i = (n - 1 - i) * (T / n) ("leading"
/// spacing, integer division), each step going from t to t' = t - T / n with alpha_bar_{t'} = 1 for
/// t' < 0 (set_alpha_to_one):
///   x0_hat = (x - sqrt(1 - ab_t) eps_hat) / sqrt(ab_t)   (prediction_type "epsilon"; "sample": x0_hat =
///            the model output and eps_hat = (x - sqrt(ab_t) x0_hat) / sqrt(1 - ab_t))
///   x0_hat clipped to [-1, 1] when clip_sample (eps_hat is not re-derived, as diffusers' default)
///   sigma = eta sqrt((1 - ab_t') / (1 - ab_t) (1 - ab_t / ab_t'))
///   x' = sqrt(ab_t') x0_hat + sqrt(1 - ab_t' - sigma^2) eps_hat + sigma z,  z ~ N(0, I) (only when eta > 0)
/// eta = 0 is deterministic DDIM; eta = 1 with n = T is DDPM's ancestral sampler with the "fixed_small"
/// posterior variance.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/rng.h"
#include "core/yaml_io.h"

namespace difftop {

/// DDPM's beta schedule: squared cosine with a cap (Nichol & Dhariwal's, diffusers' squaredcos_cap_v2) or
/// linear from beta_start to beta_end.
enum class BetaSchedule { kSquaredCosCapV2, kLinear };
DIFFTOP_ENUM_NAMES(BetaSchedule, {BetaSchedule::kSquaredCosCapV2, "squaredcos_cap_v2"}, {BetaSchedule::kLinear, "linear"})

/// What the denoiser predicts: the noise (Diffusion Policy's default) or the clean sample x0.
enum class PredictionType { kEpsilon, kSample };
DIFFTOP_ENUM_NAMES(PredictionType, {PredictionType::kEpsilon, "epsilon"}, {PredictionType::kSample, "sample"})

struct NoiseScheduleConfig {
  /// Diffusion steps T of training.
  int num_train_timesteps = 100;
  BetaSchedule beta_schedule = BetaSchedule::kSquaredCosCapV2;
  /// linear only.
  double beta_start = 1e-4;
  double beta_end = 0.02;
  /// Clip the predicted clean sample to the action box [-1, 1] at every sampling step.
  bool clip_sample = true;
  PredictionType prediction_type = PredictionType::kEpsilon;

  template <class A>
  void Serialize(A* a) {
    a->Visit("num_train_timesteps", &num_train_timesteps, Constraint::Range(1, 10000));
    a->Visit("beta_schedule", &beta_schedule);
    a->Visit("beta_start", &beta_start, Constraint::Range(0.0, 1.0));
    a->Visit("beta_end", &beta_end, Constraint::Range(0.0, 1.0));
    a->Visit("clip_sample", &clip_sample);
    a->Visit("prediction_type", &prediction_type);
    a->Require(beta_schedule != BetaSchedule::kLinear || (beta_start > 0.0 && beta_start <= beta_end && beta_end < 1.0),
               "a linear beta schedule needs 0 < beta_start <= beta_end < 1");
  }
};

/// Immutable after construction; safe to share between threads.
class NoiseSchedule {
 public:
  explicit NoiseSchedule(const NoiseScheduleConfig& config);

  const NoiseScheduleConfig& config() const { return config_; }
  int num_train_timesteps() const { return config_.num_train_timesteps; }
  const std::vector<double>& betas() const { return betas_; }
  const std::vector<double>& alphas_cumprod() const { return alphas_cumprod_; }

  /// sqrt(ab_t) x0 + sqrt(1 - ab_t) eps, t in [0, T) (std::out_of_range otherwise).
  Eigen::MatrixXf AddNoise(const Eigen::MatrixXf& x0, const Eigen::MatrixXf& eps, int t) const;
  /// Per column b, timestep t[b]: x_t = sqrt(ab) x0 + sqrt(1 - ab) eps, into *xt.
  void AddNoise(const Eigen::MatrixXf& x0, const Eigen::MatrixXf& eps, const std::vector<int>& t,
                Eigen::MatrixXf* xt) const;
  /// The training target for the denoiser's output: eps ("epsilon") or x0 ("sample").
  const Eigen::MatrixXf& Target(const Eigen::MatrixXf& x0, const Eigen::MatrixXf& eps) const {
    return config_.prediction_type == PredictionType::kEpsilon ? eps : x0;
  }

  /// The n DDIM timesteps, descending (see the file comment). std::invalid_argument unless 1 <= n <= T.
  std::vector<int> DdimTimesteps(int num_inference_steps) const;
  /// One DDIM step from timestep t (of an n-step schedule) for every column of *x, given the denoiser's
  /// output at (x, t). eta > 0 draws sigma z from *rng (which may be null when eta = 0).
  void DdimStep(int t, int num_inference_steps, double eta, const Eigen::MatrixXf& model_output,
                Eigen::MatrixXf* x, Rng* rng) const;

 private:
  NoiseScheduleConfig config_;
  std::vector<double> betas_, alphas_cumprod_;
};

}  // namespace difftop
