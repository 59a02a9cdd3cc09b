#include "tasks/control_rewards.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace difftop {

double Tolerance(double x, double lower, double upper, double margin, Sigmoid sigmoid, double value_at_margin) {
  if (lower > upper) throw std::invalid_argument("Tolerance: lower bound must be <= upper bound");
  if (margin < 0.0) throw std::invalid_argument("Tolerance: margin must be non-negative");
  const bool strict = sigmoid == Sigmoid::kGaussian;
  if (value_at_margin >= 1.0 || value_at_margin < 0.0 || (strict && value_at_margin <= 0.0)) {
    throw std::invalid_argument("Tolerance: value_at_margin must be in (0, 1) for gaussian, [0, 1) otherwise");
  }
  if (x >= lower && x <= upper) return 1.0;
  if (margin == 0.0) return 0.0;
  const double d = (x < lower ? lower - x : x - upper) / margin;
  switch (sigmoid) {
    case Sigmoid::kGaussian: {
      const double s = d * std::sqrt(-2.0 * std::log(value_at_margin));
      return std::exp(-0.5 * s * s);
    }
    case Sigmoid::kLinear: {
      const double s = d * (1.0 - value_at_margin);
      return s < 1.0 ? 1.0 - s : 0.0;
    }
    case Sigmoid::kQuadratic: {
      const double s = d * std::sqrt(1.0 - value_at_margin);
      return s < 1.0 ? 1.0 - s * s : 0.0;
    }
  }
  return 0.0;
}

double ClipAction(float a) { return std::isfinite(a) ? std::clamp(static_cast<double>(a), -1.0, 1.0) : 0.0; }

}  // namespace difftop
