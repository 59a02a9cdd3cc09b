#include "core/nn/max_pool_groups.h"

#include <stdexcept>

#include "core/parallel.h"

namespace difftop::nn {
namespace {

struct MaxPoolCache : LayerCache {
  Eigen::Matrix<Index, Eigen::Dynamic, Eigen::Dynamic> argmax;  // C x B, the winning n of each (c, b)
};

// out(c, b) = in(c, (b N + argmax(c, b)) K + k) for every k: the scatter / gather shared by all passes.
template <class T>
void Gather(const MaxPoolCache& cache, Index n, const Matrix<T>& in, Matrix<T>* out) {
  const Index channels = cache.argmax.rows(), batch = cache.argmax.cols();
  const Index k = in.cols() / (batch * n);
  out->resize(channels, batch * k);
  for (Index b = 0; b < batch; ++b) {
    for (Index kk = 0; kk < k; ++kk) {
      for (Index c = 0; c < channels; ++c)
        (*out)(c, b * k + kk) = in(c, (b * n + cache.argmax(c, b)) * k + kk);
    }
  }
}

// Groups per task of ParallelFor (fixed: tasks write disjoint columns, so any thread count gives the same
// result).
constexpr Index kGroupsPerTask = 4;

template <class T>
void Scatter(const MaxPoolCache& cache, Index n, const Matrix<T>& in, Matrix<T>* out) {
  const Index channels = cache.argmax.rows(), batch = cache.argmax.cols();
  out->resize(channels, batch * n);
  ParallelFor(NumChunks(batch, kGroupsPerTask), [&](int64_t t) {
    const Index b0 = ChunkBegin(t, kGroupsPerTask), b1 = ChunkEnd(t, batch, kGroupsPerTask);
    out->middleCols(b0 * n, (b1 - b0) * n).setZero();
    for (Index b = b0; b < b1; ++b) {
      const Index* arg = cache.argmax.col(b).data();
      T* group = out->col(b * n).data();  // the n columns of group b, channels values each
      const T* g = in.col(b).data();
      for (Index c = 0; c < channels; ++c) group[arg[c] * channels + c] = g[c];
    }
  });
}

}  // namespace

template <class T>
MaxPoolGroups<T>::MaxPoolGroups(Index channels, Index group_size)
    : channels_(channels), group_size_(group_size) {
  if (channels < 1 || group_size < 1) throw std::invalid_argument("MaxPoolGroups: sizes must be positive");
}

template <class T>
Index MaxPoolGroups<T>::OutputCols(Index in_cols) const {
  if (in_cols < group_size_ || in_cols % group_size_ != 0) {
    throw std::invalid_argument("MaxPoolGroups: input columns (" + std::to_string(in_cols) +
                                ") must be a positive multiple of the group size " +
                                std::to_string(group_size_));
  }
  return in_cols / group_size_;
}

template <class T>
std::unique_ptr<LayerCache> MaxPoolGroups<T>::NewCache() const {
  return std::make_unique<MaxPoolCache>();
}

template <class T>
void MaxPoolGroups<T>::Forward(const T*, const Matrix<T>& X, Matrix<T>* Y, LayerCache* cache,
                               const ForwardContext&) const {
  auto* c = static_cast<MaxPoolCache*>(cache);
  const Index batch = OutputCols(X.cols()), n = group_size_, channels = channels_;
  c->argmax.resize(channels, batch);
  Y->resize(channels, batch);
  // Column by column (contiguous channels, vectorized compare-and-select) rather than row by row.
  ParallelFor(NumChunks(batch, kGroupsPerTask), [&](int64_t t) {
    for (Index b = ChunkBegin(t, kGroupsPerTask); b < ChunkEnd(t, batch, kGroupsPerTask); ++b) {
      T* value = Y->col(b).data();
      Index* best = c->argmax.col(b).data();
      const T* first = X.col(b * n).data();
      for (Index ch = 0; ch < channels; ++ch) {
        value[ch] = first[ch];
        best[ch] = 0;
      }
      for (Index i = 1; i < n; ++i) {
        const T* x = X.col(b * n + i).data();
        for (Index ch = 0; ch < channels; ++ch) {
          const bool greater = x[ch] > value[ch];  // strict: ties keep the lowest index
          value[ch] = greater ? x[ch] : value[ch];
          best[ch] = greater ? i : best[ch];
        }
      }
    }
  });
}

template <class T>
void MaxPoolGroups<T>::Backward(const T*, const Matrix<T>&, const Matrix<T>&, const Matrix<T>& dY,
                                LayerCache* cache, Matrix<T>* dX, T*) const {
  if (dX != nullptr) Scatter(*static_cast<const MaxPoolCache*>(cache), group_size_, dY, dX);
}

template <class T>
void MaxPoolGroups<T>::Tangent(const T*, const Matrix<T>&, const Matrix<T>&, const Matrix<T>& Xdot,
                               LayerCache* cache, Matrix<T>* Ydot) const {
  Gather(*static_cast<const MaxPoolCache*>(cache), group_size_, Xdot, Ydot);
}

template <class T>
void MaxPoolGroups<T>::TangentBackward(const T*, const Matrix<T>&, const Matrix<T>&, const Matrix<T>&,
                                       const Matrix<T>&, const Matrix<T>& Ybar, const Matrix<T>& Ydotbar,
                                       LayerCache* cache, Matrix<T>* Xbar, Matrix<T>* Xdotbar, T*) const {
  const auto& c = *static_cast<const MaxPoolCache*>(cache);
  if (Xbar != nullptr) Scatter(c, group_size_, Ybar, Xbar);
  if (Xdotbar != nullptr) Scatter(c, group_size_, Ydotbar, Xdotbar);
}

template class MaxPoolGroups<float>;
template class MaxPoolGroups<double>;

}  // namespace difftop::nn
