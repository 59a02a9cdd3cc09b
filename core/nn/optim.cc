#include "core/nn/optim.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "core/parallel.h"

namespace difftop::nn {

double LrMultiplier(const LrScheduleConfig& s, int64_t step) {
  if (step < s.warmup_steps) return static_cast<double>(step) / static_cast<double>(s.warmup_steps);
  switch (s.kind) {
    case LrScheduleKind::kConstant:
      return 1.0;
    case LrScheduleKind::kCosine: {
      const double span = static_cast<double>(std::max<int64_t>(s.total_steps - s.warmup_steps, 1));
      const double progress = std::clamp(static_cast<double>(step - s.warmup_steps) / span, 0.0, 1.0);
      return s.min_lr_ratio + (1.0 - s.min_lr_ratio) * 0.5 * (1.0 + std::cos(M_PI * progress));
    }
  }
  throw std::invalid_argument("LrMultiplier: unknown schedule kind " + std::to_string(static_cast<int>(s.kind)) +
                              " (valid: constant, cosine)");
}

namespace {

// Optimizer math runs over fixed blocks of the flat vector: each block's passes stay in cache, the blocks
// are the tasks of ParallelFor (bit-identical for any thread count: every value is elementwise, and the
// norm adds one partial per block in block order).
constexpr Index kBlock = 16384;

// The gradient's squared L2 norm: per-block partial sums, added in block order in double.
template <class T>
double SquaredNorm(const Vector<T>& v, std::vector<double>* partials) {
  const Index n = v.size(), blocks = NumChunks(n, kBlock);
  partials->assign(static_cast<std::size_t>(blocks), 0.0);
  ParallelFor(blocks, [&](int64_t t) {
    const Index b = ChunkBegin(t, kBlock), e = ChunkEnd(t, n, kBlock);
    // A block's sum in T (Eigen's vectorized tree reduction), the blocks' sums in double.
    (*partials)[static_cast<std::size_t>(t)] = static_cast<double>(v.segment(b, e - b).squaredNorm());
  });
  double total = 0.0;
  for (double s : *partials) total += s;
  return total;
}

}  // namespace

template <class T>
double ClipGradNorm(double max_norm, Vector<T>* grad) {
  std::vector<double> partials;
  const double norm = std::sqrt(SquaredNorm(*grad, &partials));
  if (max_norm > 0.0 && norm > max_norm) *grad *= static_cast<T>(max_norm / (norm + 1e-6));
  return norm;
}

template <class T>
Adam<T>::Adam(Index num_parameters, const AdamConfig& config)
    : config_(config),
      m_(Vector<T>::Zero(num_parameters)),
      v_(Vector<T>::Zero(num_parameters)),
      g_(num_parameters) {
  CheckValid(config, "Adam");
}

template <class T>
AdamStepInfo Adam<T>::Step(const Vector<T>& grad, Vector<T>* params) {
  if (grad.size() != m_.size() || params->size() != m_.size()) {
    throw std::invalid_argument("Adam::Step: expected " + std::to_string(m_.size()) + " values, got grad " +
                                std::to_string(grad.size()) + " and params " +
                                std::to_string(params->size()));
  }
  AdamStepInfo info;
  info.lr = current_lr();
  info.grad_norm = std::sqrt(SquaredNorm(grad, &partials_));
  // The clipped gradient is grad * clip (ClipGradNorm's factor), formed block by block.
  const bool clip = config_.grad_clip_norm > 0.0 && info.grad_norm > config_.grad_clip_norm;
  const T clip_scale = static_cast<T>(clip ? config_.grad_clip_norm / (info.grad_norm + 1e-6) : 1.0);
  const T lr = static_cast<T>(info.lr);
  const T wd = static_cast<T>(config_.weight_decay);
  const bool decay = config_.weight_decay > 0.0, decoupled = config_.kind == OptimizerKind::kAdamW;
  ++step_;
  const T b1 = static_cast<T>(config_.beta1), b2 = static_cast<T>(config_.beta2);
  const double bc1 = 1.0 - std::pow(config_.beta1, static_cast<double>(step_));
  const double bc2 = 1.0 - std::pow(config_.beta2, static_cast<double>(step_));
  // torch's form: theta -= (lr / bc1) * m / (sqrt(v) / sqrt(bc2) + eps)
  const T step_size = static_cast<T>(info.lr / bc1);
  const T inv_sqrt_bc2 = static_cast<T>(1.0 / std::sqrt(bc2));
  const T eps = static_cast<T>(config_.eps);
  const Index n = m_.size();
  ParallelFor(NumChunks(n, kBlock), [&](int64_t t) {
    const Index b = ChunkBegin(t, kBlock), len = ChunkEnd(t, n, kBlock) - b;
    auto p = params->segment(b, len).array();
    auto g = g_.segment(b, len).array();  // this block's own scratch
    g = grad.segment(b, len).array();
    if (clip) g *= clip_scale;
    if (decay) {
      if (decoupled) {
        p *= T(1) - lr * wd;
      } else {
        g += wd * p;
      }
    }
    auto m = m_.segment(b, len).array();
    auto v = v_.segment(b, len).array();
    m = b1 * m + (T(1) - b1) * g;
    v = b2 * v + (T(1) - b2) * g.square();
    p -= step_size * m / (v.sqrt() * inv_sqrt_bc2 + eps);
  });
  return info;
}

template <class T>
void Adam<T>::SetState(int64_t step, const Vector<T>& first_moment, const Vector<T>& second_moment) {
  if (first_moment.size() != m_.size() || second_moment.size() != m_.size() || step < 0) {
    throw std::invalid_argument("Adam::SetState: expected moments of " + std::to_string(m_.size()) +
                                " values and step >= 0");
  }
  step_ = step;
  m_ = first_moment;
  v_ = second_moment;
}

template <class T>
Ema<T>::Ema(const Vector<T>& initial, const EmaConfig& config) : config_(config), weights_(initial) {
  CheckValid(config, "Ema");
}

template <class T>
double Ema<T>::decay() const {
  if (!config_.warmup) return config_.max_decay;
  const double step = static_cast<double>(std::max<int64_t>(0, step_ - config_.update_after_step - 1));
  if (step <= 0.0) return 0.0;
  const double value = 1.0 - std::pow(1.0 + step / config_.inv_gamma, -config_.power);
  return std::clamp(value, config_.min_decay, config_.max_decay);
}

template <class T>
void Ema<T>::Update(const Vector<T>& params) {
  if (params.size() != weights_.size()) {
    throw std::invalid_argument("Ema::Update: expected " + std::to_string(weights_.size()) + " values, got " +
                                std::to_string(params.size()));
  }
  const T d = static_cast<T>(decay());
  const Index n = params.size();
  ParallelFor(NumChunks(n, kBlock), [&](int64_t t) {
    const Index b = ChunkBegin(t, kBlock), len = ChunkEnd(t, n, kBlock) - b;
    weights_.segment(b, len) = d * weights_.segment(b, len) + (T(1) - d) * params.segment(b, len);
  });
  ++step_;
}

template <class T>
void Ema<T>::SetState(int64_t optimization_step, const Vector<T>& weights) {
  if (weights.size() != weights_.size() || optimization_step < 0) {
    throw std::invalid_argument("Ema::SetState: expected " + std::to_string(weights_.size()) +
                                " weights and a step >= 0");
  }
  step_ = optimization_step;
  weights_ = weights;
}

template double ClipGradNorm<float>(double, Vector<float>*);
template double ClipGradNorm<double>(double, Vector<double>*);
template class Adam<float>;
template class Adam<double>;
template class Ema<float>;
template class Ema<double>;

}  // namespace difftop::nn
