#include "core/nn/init.h"

#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace difftop::nn {

template <class T>
void KaimingUniform(Index rows, Index cols, Index fan_in, double gain, Rng* rng, T* w) {
  const double bound = gain * std::sqrt(3.0 / static_cast<double>(std::max<Index>(fan_in, 1)));
  for (Index i = 0; i < rows * cols; ++i) w[i] = static_cast<T>(rng->Uniform(-bound, bound));
}

template <class T>
void KaimingNormal(Index rows, Index cols, Index fan_in, double gain, Rng* rng, T* w) {
  const double stddev = gain / std::sqrt(static_cast<double>(std::max<Index>(fan_in, 1)));
  for (Index i = 0; i < rows * cols; ++i) w[i] = static_cast<T>(stddev * rng->Normal());
}

template <class T>
void Orthogonal(Index rows, Index cols, double gain, Rng* rng, T* w) {
  const Index big = std::max(rows, cols), small = std::min(rows, cols);
  Eigen::MatrixXd a(big, small);
  for (Index i = 0; i < a.size(); ++i) a.data()[i] = rng->Normal();
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(a);
  Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(big, small);
  for (Index j = 0; j < small; ++j) {
    if (qr.matrixQR()(j, j) < 0.0) q.col(j) *= -1.0;
  }
  Eigen::Map<Matrix<T>> out(w, rows, cols);
  if (rows >= cols) {
    out = (gain * q).cast<T>();
  } else {
    out = (gain * q.transpose()).cast<T>();
  }
}

template <class T>
void InitializeWeight(const InitSpec& spec, Index rows, Index cols, Index fan_in, Rng* rng, T* w) {
  switch (spec.scheme) {
    case InitScheme::kKaimingUniform:
      KaimingUniform(rows, cols, fan_in, spec.gain, rng, w);
      return;
    case InitScheme::kKaimingNormal:
      KaimingNormal(rows, cols, fan_in, spec.gain, rng, w);
      return;
    case InitScheme::kOrthogonal:
      Orthogonal(rows, cols, spec.gain, rng, w);
      return;
    case InitScheme::kZero:
      std::fill(w, w + rows * cols, T(0));
      return;
  }
  throw std::invalid_argument("InitializeWeight: unknown scheme");
}

#define DIFFTOP_NN_INIT(T)                                                \
  template void KaimingUniform<T>(Index, Index, Index, double, Rng*, T*); \
  template void KaimingNormal<T>(Index, Index, Index, double, Rng*, T*);  \
  template void Orthogonal<T>(Index, Index, double, Rng*, T*);            \
  template void InitializeWeight<T>(const InitSpec&, Index, Index, Index, Rng*, T*);
DIFFTOP_NN_INIT(float)
DIFFTOP_NN_INIT(double)
#undef DIFFTOP_NN_INIT

}  // namespace difftop::nn
