#include "core/nn/group_norm.h"

#include <cmath>
#include <stdexcept>
#include <vector>

#include "core/parallel.h"

namespace difftop::nn {
namespace {

// Columns per task of ParallelFor (core/parallel.h): fixed, so the order in which the parameter gradient's
// partial sums are added does not depend on the thread count.
constexpr Index kColumnsPerTask = 16;

template <class T>
struct GroupNormCache : LayerCache {
  Matrix<T> xhat;  // normalized input, (L C) x B
  Matrix<T> rstd;  // 1 / sqrt(var + eps), G x B
  // Per task: scratch a (C x L) and the partial parameter gradient [dgain; dbias] (2 C).
  std::vector<Matrix<T>> a;
  std::vector<Vector<T>> grad;
  void Reserve(Index tasks) {
    if (static_cast<Index>(a.size()) >= tasks) return;
    a.resize(tasks);
    grad.resize(tasks);
  }
};

}  // namespace

template <class T>
GroupNorm<T>::GroupNorm(Index groups, Index channels, Index length, double eps)
    : groups_(groups), channels_(channels), length_(length), eps_(eps) {
  if (groups < 1 || channels < 1 || length < 1 || channels % groups != 0) {
    throw std::invalid_argument(
        "GroupNorm: need positive groups, channels and length with groups dividing "
        "channels; got groups = " +
        std::to_string(groups) + ", channels = " + std::to_string(channels) +
        ", length = " + std::to_string(length));
  }
}

template <class T>
std::vector<ParameterTensor> GroupNorm<T>::parameter_tensors() const {
  return {{"weight", {channels_}, 0}, {"bias", {channels_}, channels_}};
}

template <class T>
void GroupNorm<T>::InitializeParameters(Rng*, T* theta) const {
  Eigen::Map<Vector<T>>(theta, channels_).setOnes();
  Eigen::Map<Vector<T>>(theta + channels_, channels_).setZero();
}

template <class T>
std::unique_ptr<LayerCache> GroupNorm<T>::NewCache() const {
  return std::make_unique<GroupNormCache<T>>();
}

// Each column viewed as a C x L matrix (column l = the channels of step l); group g = rows g Cg .. of it.
template <class T>
void GroupNorm<T>::Forward(const T* theta, const Matrix<T>& X, Matrix<T>* Y, LayerCache* cache,
                           const ForwardContext&) const {
  auto* c = static_cast<GroupNormCache<T>*>(cache);
  const Eigen::Map<const Vector<T>> gain(theta, channels_), bias(theta + channels_, channels_);
  const Index batch = X.cols(), cg = channels_ / groups_;
  const T n = T(cg * length_);
  c->xhat.resize(in_rows(), batch);
  c->rstd.resize(groups_, batch);
  Y->resize(in_rows(), batch);
  ParallelFor(NumChunks(batch, kColumnsPerTask), [&](int64_t t) {
    for (Index b = ChunkBegin(t, kColumnsPerTask); b < ChunkEnd(t, batch, kColumnsPerTask); ++b) {
      const Eigen::Map<const Matrix<T>> x(X.col(b).data(), channels_, length_);
      Eigen::Map<Matrix<T>> xhat(c->xhat.col(b).data(), channels_, length_);
      for (Index g = 0; g < groups_; ++g) {
        const T mean = x.middleRows(g * cg, cg).sum() / n;
        xhat.middleRows(g * cg, cg).array() = x.middleRows(g * cg, cg).array() - mean;
        const T r = T(1) / std::sqrt(xhat.middleRows(g * cg, cg).squaredNorm() / n + T(eps_));
        c->rstd(g, b) = r;
        xhat.middleRows(g * cg, cg) *= r;
      }
      Eigen::Map<Matrix<T>> y(Y->col(b).data(), channels_, length_);
      y = (xhat.array().colwise() * gain.array()).colwise() + bias.array();
    }
  });
}

template <class T>
void GroupNorm<T>::Backward(const T* theta, const Matrix<T>&, const Matrix<T>&, const Matrix<T>& dY,
                            LayerCache* cache, Matrix<T>* dX, T* grad) const {
  // Per group, with a = gain .* dy: dx = r (a - mean(a) - xhat mean(a .* xhat)).
  auto* c = static_cast<GroupNormCache<T>*>(cache);
  const Eigen::Map<const Vector<T>> gain(theta, channels_);
  const Index batch = dY.cols(), cg = channels_ / groups_, tasks = NumChunks(batch, kColumnsPerTask);
  const T n = T(cg * length_);
  if (dX != nullptr) dX->resize(in_rows(), batch);
  c->Reserve(tasks);
  ParallelFor(tasks, [&](int64_t t) {
    if (grad != nullptr) c->grad[t].setZero(2 * channels_);
    for (Index b = ChunkBegin(t, kColumnsPerTask); b < ChunkEnd(t, batch, kColumnsPerTask); ++b) {
      const Eigen::Map<const Matrix<T>> dy(dY.col(b).data(), channels_, length_);
      const Eigen::Map<const Matrix<T>> xhat(c->xhat.col(b).data(), channels_, length_);
      if (grad != nullptr) {
        c->grad[t].head(channels_) += (dy.array() * xhat.array()).rowwise().sum().matrix();
        c->grad[t].tail(channels_) += dy.rowwise().sum();
      }
      if (dX == nullptr) continue;
      Eigen::Map<Matrix<T>> dx(dX->col(b).data(), channels_, length_);
      Matrix<T>& a_all = c->a[t];
      a_all = dy.array().colwise() * gain.array();
      for (Index g = 0; g < groups_; ++g) {
        const auto a = a_all.middleRows(g * cg, cg);
        const auto xh = xhat.middleRows(g * cg, cg);
        const T mean_a = a.sum() / n, mean_ax = (a.array() * xh.array()).sum() / n;
        dx.middleRows(g * cg, cg).array() = c->rstd(g, b) * (a.array() - mean_a - xh.array() * mean_ax);
      }
    }
  });
  if (grad == nullptr) return;
  // The tasks' partial sums, added in task order (the same for every thread count).
  Eigen::Map<Vector<T>> g(grad, 2 * channels_);
  for (Index t = 0; t < tasks; ++t) g += c->grad[t];
}

template <class T>
void GroupNorm<T>::Tangent(const T* theta, const Matrix<T>&, const Matrix<T>&, const Matrix<T>& Xdot,
                           LayerCache* cache, Matrix<T>* Ydot) const {
  // The Jacobian of xhat is r (v - mean(v) - xhat mean(xhat .* v)) per group; ydot = gain .* that.
  auto* c = static_cast<GroupNormCache<T>*>(cache);
  const Eigen::Map<const Vector<T>> gain(theta, channels_);
  const Index batch = c->xhat.cols(), k = Xdot.cols() / batch, cg = channels_ / groups_, cols = Xdot.cols();
  const T n = T(cg * length_);
  Ydot->resize(in_rows(), cols);
  ParallelFor(NumChunks(cols, kColumnsPerTask), [&](int64_t t) {
    for (Index j = ChunkBegin(t, kColumnsPerTask); j < ChunkEnd(t, cols, kColumnsPerTask); ++j) {
      const Index b = j / k;
      const Eigen::Map<const Matrix<T>> v(Xdot.col(j).data(), channels_, length_);
      const Eigen::Map<const Matrix<T>> xhat(c->xhat.col(b).data(), channels_, length_);
      Eigen::Map<Matrix<T>> ydot(Ydot->col(j).data(), channels_, length_);
      for (Index g = 0; g < groups_; ++g) {
        const auto vg = v.middleRows(g * cg, cg);
        const auto xh = xhat.middleRows(g * cg, cg);
        const T mean_v = vg.sum() / n, mean_xv = (xh.array() * vg.array()).sum() / n;
        ydot.middleRows(g * cg, cg).array() = c->rstd(g, b) * (vg.array() - mean_v - xh.array() * mean_xv);
      }
      ydot = ydot.array().colwise() * gain.array();
    }
  });
}

template class GroupNorm<float>;
template class GroupNorm<double>;

}  // namespace difftop::nn
