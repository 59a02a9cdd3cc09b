#include "core/nn/normalizer.h"

#include <cmath>
#include <stdexcept>

namespace difftop::nn {

Normalizer Normalizer::Identity(Index dim) {
  return FromScaleOffset(Kind::kIdentity, Eigen::VectorXd::Ones(dim), Eigen::VectorXd::Zero(dim));
}

Normalizer Normalizer::FitMinMax(const Eigen::MatrixXd& data, double range_eps) {
  if (data.cols() < 1) throw std::invalid_argument("Normalizer::FitMinMax: no samples");
  const Eigen::VectorXd lo = data.rowwise().minCoeff(), hi = data.rowwise().maxCoeff();
  Eigen::VectorXd scale(data.rows()), offset(data.rows());
  for (Index i = 0; i < data.rows(); ++i) {
    const double range = hi(i) - lo(i);
    if (range < range_eps) {
      scale(i) = 1.0;
      offset(i) = -0.5 * (lo(i) + hi(i));
    } else {
      scale(i) = 2.0 / range;
      offset(i) = -1.0 - scale(i) * lo(i);
    }
  }
  return FromScaleOffset(Kind::kMinMax, scale, offset);
}

Normalizer Normalizer::FitMeanStd(const Eigen::MatrixXd& data, double std_eps) {
  if (data.cols() < 1) throw std::invalid_argument("Normalizer::FitMeanStd: no samples");
  const Eigen::VectorXd mean = data.rowwise().mean();
  const Eigen::VectorXd var = (data.colwise() - mean).array().square().rowwise().mean();
  Eigen::VectorXd scale(data.rows());
  for (Index i = 0; i < data.rows(); ++i) scale(i) = 1.0 / std::max(std::sqrt(var(i)), std_eps);
  return FromScaleOffset(Kind::kMeanStd, scale, -mean.cwiseProduct(scale));
}

Normalizer Normalizer::FromScaleOffset(Kind kind, const Eigen::VectorXd& scale,
                                       const Eigen::VectorXd& offset) {
  if (scale.size() != offset.size()) {
    throw std::invalid_argument("Normalizer: scale has " + std::to_string(scale.size()) +
                                " entries, offset " + std::to_string(offset.size()));
  }
  for (Index i = 0; i < scale.size(); ++i) {
    if (!(std::isfinite(scale(i)) && scale(i) != 0.0) || !std::isfinite(offset(i))) {
      throw std::invalid_argument("Normalizer: scale must be finite and non-zero, offset finite (entry " +
                                  std::to_string(i) + ")");
    }
  }
  Normalizer n;
  n.kind_ = kind;
  n.scale_ = scale;
  n.offset_ = offset;
  return n;
}

template <class T>
Matrix<T> Normalizer::Normalize(const Matrix<T>& X) const {
  if (X.rows() != dim()) {
    throw std::invalid_argument("Normalizer::Normalize: expected " + std::to_string(dim()) + " rows, got " +
                                std::to_string(X.rows()));
  }
  const Vector<T> s = scale_.cast<T>(), o = offset_.cast<T>();
  return ((X.array().colwise() * s.array()).colwise() + o.array()).matrix();
}

template <class T>
Matrix<T> Normalizer::Unnormalize(const Matrix<T>& Y) const {
  if (Y.rows() != dim()) {
    throw std::invalid_argument("Normalizer::Unnormalize: expected " + std::to_string(dim()) + " rows, got " +
                                std::to_string(Y.rows()));
  }
  const Vector<T> s = scale_.cast<T>(), o = offset_.cast<T>();
  return ((Y.array().colwise() - o.array()).colwise() / s.array()).matrix();
}

template Matrix<float> Normalizer::Normalize<float>(const Matrix<float>&) const;
template Matrix<double> Normalizer::Normalize<double>(const Matrix<double>&) const;
template Matrix<float> Normalizer::Unnormalize<float>(const Matrix<float>&) const;
template Matrix<double> Normalizer::Unnormalize<double>(const Matrix<double>&) const;

}  // namespace difftop::nn
