#include "baselines/diffusion_schedule.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace difftop {

NoiseSchedule::NoiseSchedule(const NoiseScheduleConfig& config) : config_(config) {
  const int n = config_.num_train_timesteps;
  CheckValid(config_, "NoiseSchedule");
  betas_.resize(n);
  if (config_.beta_schedule == BetaSchedule::kSquaredCosCapV2) {
    auto f = [](double u) {
      const double c = std::cos((u + 0.008) / 1.008 * std::numbers::pi / 2.0);
      return c * c;
    };
    for (int t = 0; t < n; ++t) betas_[t] = std::min(1.0 - f((t + 1.0) / n) / f(double(t) / n), 0.999);
  } else {
    for (int t = 0; t < n; ++t) {
      betas_[t] = n == 1 ? config_.beta_start
                         : config_.beta_start + (config_.beta_end - config_.beta_start) * t / (n - 1.0);
    }
  }
  alphas_cumprod_.resize(n);
  double prod = 1.0;
  for (int t = 0; t < n; ++t) alphas_cumprod_[t] = prod *= 1.0 - betas_[t];
}

Eigen::MatrixXf NoiseSchedule::AddNoise(const Eigen::MatrixXf& x0, const Eigen::MatrixXf& eps, int t) const {
  Eigen::MatrixXf xt;
  AddNoise(x0, eps, std::vector<int>(x0.cols(), t), &xt);
  return xt;
}

void NoiseSchedule::AddNoise(const Eigen::MatrixXf& x0, const Eigen::MatrixXf& eps, const std::vector<int>& t,
                             Eigen::MatrixXf* xt) const {
  if (eps.rows() != x0.rows() || eps.cols() != x0.cols() ||
      static_cast<Eigen::Index>(t.size()) != x0.cols()) {
    throw std::invalid_argument("NoiseSchedule::AddNoise: x0, eps and the timesteps do not match");
  }
  xt->resize(x0.rows(), x0.cols());
  for (Eigen::Index b = 0; b < x0.cols(); ++b) {
    const double ab = alphas_cumprod_.at(t[b]);
    xt->col(b) =
        static_cast<float>(std::sqrt(ab)) * x0.col(b) + static_cast<float>(std::sqrt(1.0 - ab)) * eps.col(b);
  }
}

std::vector<int> NoiseSchedule::DdimTimesteps(int num_inference_steps) const {
  const int n = num_train_timesteps();
  if (num_inference_steps < 1 || num_inference_steps > n) {
    throw std::invalid_argument("NoiseSchedule::DdimTimesteps: num_inference_steps must be in [1, " +
                                std::to_string(n) + "], got " + std::to_string(num_inference_steps));
  }
  const int ratio = n / num_inference_steps;
  std::vector<int> out(num_inference_steps);
  for (int i = 0; i < num_inference_steps; ++i) out[i] = (num_inference_steps - 1 - i) * ratio;
  return out;
}

void NoiseSchedule::DdimStep(int t, int num_inference_steps, double eta, const Eigen::MatrixXf& model_output,
                             Eigen::MatrixXf* x, Rng* rng) const {
  if (model_output.rows() != x->rows() || model_output.cols() != x->cols()) {
    throw std::invalid_argument("NoiseSchedule::DdimStep: the model output does not match the sample");
  }
  if (eta > 0.0 && rng == nullptr)
    throw std::invalid_argument("NoiseSchedule::DdimStep: eta > 0 needs an Rng");
  const int prev = t - num_train_timesteps() / num_inference_steps;
  const double ab = alphas_cumprod_.at(t), ab_prev = prev >= 0 ? alphas_cumprod_.at(prev) : 1.0;
  const double sigma = eta * std::sqrt((1.0 - ab_prev) / (1.0 - ab) * (1.0 - ab / ab_prev));
  const float sqrt_ab = static_cast<float>(std::sqrt(ab)),
              sqrt_1mab = static_cast<float>(std::sqrt(1.0 - ab));
  const float c_x0 = static_cast<float>(std::sqrt(ab_prev));
  const float c_eps = static_cast<float>(std::sqrt(std::max(0.0, 1.0 - ab_prev - sigma * sigma)));
  const bool epsilon = config_.prediction_type == PredictionType::kEpsilon;
  for (Eigen::Index i = 0; i < x->size(); ++i) {
    const float xi = x->data()[i], out = model_output.data()[i];
    float x0 = epsilon ? (xi - sqrt_1mab * out) / sqrt_ab : out;
    const float eps = epsilon ? out : (xi - sqrt_ab * x0) / sqrt_1mab;
    if (config_.clip_sample) x0 = std::clamp(x0, -1.0f, 1.0f);
    float next = c_x0 * x0 + c_eps * eps;
    if (sigma > 0.0) next += static_cast<float>(sigma * rng->Normal());
    x->data()[i] = next;
  }
}

}  // namespace difftop
