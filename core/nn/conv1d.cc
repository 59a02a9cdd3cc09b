#include "core/nn/conv1d.h"

#include <algorithm>
#include <stdexcept>
#include <vector>

#include "core/nn/init.h"
#include "core/parallel.h"

namespace difftop::nn {
namespace {

// Samples per task of ParallelFor (core/parallel.h): fixed, so the tasks' boundaries, their GEMM shapes and
// the order in which partial parameter gradients are added do not depend on the thread count.
constexpr Index kSamplesPerTask = 16;

template <class T>
struct Conv1dCache : LayerCache {
  Matrix<T> cols;   // (C k) x (B n) patches
  Matrix<T> dcols;  // their adjoint
  // Per task: partial weight and bias gradients.
  std::vector<Matrix<T>> dw;
  std::vector<Vector<T>> db;
  void Reserve(Index tasks) {
    if (static_cast<Index>(dw.size()) >= tasks) return;
    dw.resize(tasks);
    db.resize(tasks);
  }
};

// The sample range [*b0, *b1) of task t.
inline void TaskSamples(int64_t t, Index batch, Index* b0, Index* b1) {
  *b0 = ChunkBegin(t, kSamplesPerTask);
  *b1 = ChunkEnd(t, batch, kSamplesPerTask);
}

// A signal of `length` steps of `channels` values per column (time-major) read through n windows of k
// steps, window o starting at step o * stride - padding: cols.col(b n + o) = [x[o s - p], ..,
// x[o s - p + k - 1]] (C values each, zeros outside [0, length)).
struct Windows {
  Index channels, length, n, kernel, stride, padding;
  // Steps [lo, hi) of window o that fall inside the signal, as offsets into the window
  // (0 <= lo <= hi <= kernel).
  void Valid(Index o, Index* lo, Index* hi) const {
    const Index start = o * stride - padding;
    *lo = std::min<Index>(kernel, std::max<Index>(0, -start));
    *hi = std::max<Index>(*lo, std::min<Index>(kernel, length - start));
  }
};

// Columns b n .. of *cols for the samples b in [b0, b1); *cols must be sized (C k) x (B n).
template <class T>
void Gather(const Windows& w, const Matrix<T>& x, Index b0, Index b1, Matrix<T>* cols) {
  const Index c = w.channels;
  for (Index b = b0; b < b1; ++b) {
    const T* src = x.col(b).data();
    for (Index o = 0; o < w.n; ++o) {
      T* dst = cols->col(b * w.n + o).data();
      Index lo, hi;
      w.Valid(o, &lo, &hi);
      const Index start = o * w.stride - w.padding;
      std::fill(dst, dst + lo * c, T(0));
      if (hi > lo) std::copy(src + (start + lo) * c, src + (start + hi) * c, dst + lo * c);
      std::fill(dst + hi * c, dst + w.kernel * c, T(0));
    }
  }
}

// The adjoint of Gather: x[step] += every window entry that read it. *x must be sized and initialized.
// Samples b in [b0, b1) only.
template <class T>
void ScatterAdd(const Windows& w, const Matrix<T>& cols, Index b0, Index b1, Matrix<T>* x) {
  const Index c = w.channels;
  for (Index b = b0; b < b1; ++b) {
    T* dst = x->col(b).data();
    for (Index o = 0; o < w.n; ++o) {
      Index lo, hi;
      w.Valid(o, &lo, &hi);
      if (hi <= lo) continue;
      const Index start = o * w.stride - w.padding;
      const T* src = cols.col(b * w.n + o).data();
      Eigen::Map<Vector<T>>(dst + (start + lo) * c, (hi - lo) * c) +=
          Eigen::Map<const Vector<T>>(src + lo * c, (hi - lo) * c);
    }
  }
}

void CheckShape(const Conv1dShape& s, const char* what) {
  if (s.in_channels < 1 || s.out_channels < 1 || s.length < 1 || s.kernel < 1 || s.stride < 1 ||
      s.padding < 0) {
    throw std::invalid_argument(std::string(what) +
                                ": channels, length, kernel and stride must be positive, padding >= 0");
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------------
// Conv1d

template <class T>
Conv1d<T>::Conv1d(const Conv1dShape& shape, InitSpec init) : s_(shape), init_(init) {
  CheckShape(s_, "Conv1d");
  if (s_.length + 2 * s_.padding < s_.kernel) {
    throw std::invalid_argument("Conv1d: kernel " + std::to_string(s_.kernel) +
                                " does not fit the padded input of " +
                                std::to_string(s_.length + 2 * s_.padding) + " steps");
  }
}

template <class T>
std::vector<ParameterTensor> Conv1d<T>::parameter_tensors() const {
  const Index n = s_.out_channels * s_.in_channels * s_.kernel;
  return {{"weight", {s_.out_channels, s_.in_channels, s_.kernel}, 0}, {"bias", {s_.out_channels}, n}};
}

template <class T>
void Conv1d<T>::InitializeParameters(Rng* rng, T* theta) const {
  const Index fan_in = s_.in_channels * s_.kernel;
  InitializeWeight(init_, s_.out_channels, fan_in, fan_in, rng, theta);
  Eigen::Map<Vector<T>>(theta + s_.out_channels * fan_in, s_.out_channels).setZero();
}

template <class T>
std::unique_ptr<LayerCache> Conv1d<T>::NewCache() const {
  return std::make_unique<Conv1dCache<T>>();
}

template <class T>
void Conv1d<T>::Apply(const T* theta, const Matrix<T>& X, bool with_bias, LayerCache* cache,
                      Matrix<T>* Y) const {
  auto* c = static_cast<Conv1dCache<T>*>(cache);
  const Index ck = s_.in_channels * s_.kernel, lo = out_length(), batch = X.cols();
  const Eigen::Map<const Matrix<T>> W(theta, s_.out_channels, ck);
  const Eigen::Map<const Vector<T>> bias(theta + s_.out_channels * ck, s_.out_channels);
  const bool pointwise = s_.kernel == 1 && s_.stride == 1 && s_.padding == 0;
  const Windows w{s_.in_channels, s_.length, lo, s_.kernel, s_.stride, s_.padding};
  Y->resize(out_rows(), batch);
  if (!pointwise) c->cols.resize(ck, batch * lo);
  // Output column b (time-major, Lo x Cout) is columns b Lo .. b Lo + Lo - 1 of a Cout x (B Lo) matrix.
  Eigen::Map<Matrix<T>> y(Y->data(), s_.out_channels, batch * lo);
  ParallelFor(NumChunks(batch, kSamplesPerTask), [&](int64_t t) {
    Index b0, b1;
    TaskSamples(t, batch, &b0, &b1);
    auto yt = y.middleCols(b0 * lo, (b1 - b0) * lo);
    if (pointwise) {
      yt.noalias() = W * Eigen::Map<const Matrix<T>>(X.data(), s_.in_channels, batch * s_.length)
                             .middleCols(b0 * s_.length, (b1 - b0) * s_.length);
    } else {
      Gather(w, X, b0, b1, &c->cols);
      yt.noalias() = W * c->cols.middleCols(b0 * lo, (b1 - b0) * lo);
    }
    if (with_bias) yt.colwise() += bias;
  });
}

template <class T>
void Conv1d<T>::Adjoint(const T* theta, const Matrix<T>& X, const Matrix<T>& dY, LayerCache* cache,
                        Matrix<T>* dX, T* dW, T* db) const {
  auto* c = static_cast<Conv1dCache<T>*>(cache);
  const Index ck = s_.in_channels * s_.kernel, lo = out_length(), batch = dY.cols(), L = s_.length;
  const Index cout = s_.out_channels, tasks = NumChunks(batch, kSamplesPerTask);
  const Eigen::Map<const Matrix<T>> W(theta, cout, ck);
  const Eigen::Map<const Matrix<T>> dy(dY.data(), cout, batch * lo);
  const Eigen::Map<const Matrix<T>> x(X.data(), s_.in_channels, batch * L);  // used when pointwise
  const bool pointwise = s_.kernel == 1 && s_.stride == 1 && s_.padding == 0;
  const Windows w{s_.in_channels, L, lo, s_.kernel, s_.stride, s_.padding};
  if (!pointwise && dW != nullptr) c->cols.resize(ck, batch * lo);
  if (dX != nullptr) dX->resize(in_rows(), batch);
  if (!pointwise && dX != nullptr) c->dcols.resize(ck, batch * lo);
  c->Reserve(tasks);
  ParallelFor(tasks, [&](int64_t t) {
    Index b0, b1;
    TaskSamples(t, batch, &b0, &b1);
    const auto dyt = dy.middleCols(b0 * lo, (b1 - b0) * lo);
    if (dW != nullptr) {
      if (pointwise) {
        c->dw[t].noalias() = dyt * x.middleCols(b0 * L, (b1 - b0) * L).transpose();
      } else {
        Gather(w, X, b0, b1, &c->cols);
        c->dw[t].noalias() = dyt * c->cols.middleCols(b0 * lo, (b1 - b0) * lo).transpose();
      }
    }
    if (db != nullptr) c->db[t].noalias() = dyt.rowwise().sum();
    if (dX == nullptr) return;
    if (pointwise) {
      Eigen::Map<Matrix<T>>(dX->data(), s_.in_channels, batch * L).middleCols(b0 * L, (b1 - b0) * L).noalias() =
          W.transpose() * dyt;
      return;
    }
    c->dcols.middleCols(b0 * lo, (b1 - b0) * lo).noalias() = W.transpose() * dyt;
    dX->middleCols(b0, b1 - b0).setZero();
    ScatterAdd(w, c->dcols, b0, b1, dX);
  });
  // The tasks' partial sums, added in task order (the same for every thread count).
  for (Index t = 0; t < tasks; ++t) {
    if (dW != nullptr) Eigen::Map<Matrix<T>>(dW, cout, ck) += c->dw[t];
    if (db != nullptr) Eigen::Map<Vector<T>>(db, cout) += c->db[t];
  }
}

template <class T>
void Conv1d<T>::Forward(const T* theta, const Matrix<T>& X, Matrix<T>* Y, LayerCache* cache,
                        const ForwardContext&) const {
  Apply(theta, X, true, cache, Y);
}

template <class T>
void Conv1d<T>::Backward(const T* theta, const Matrix<T>& X, const Matrix<T>&, const Matrix<T>& dY,
                         LayerCache* cache, Matrix<T>* dX, T* grad) const {
  const Index nw = s_.out_channels * s_.in_channels * s_.kernel;
  Adjoint(theta, X, dY, cache, dX, grad, grad != nullptr ? grad + nw : nullptr);
}

template <class T>
void Conv1d<T>::Tangent(const T* theta, const Matrix<T>&, const Matrix<T>&, const Matrix<T>& Xdot,
                        LayerCache* cache, Matrix<T>* Ydot) const {
  Apply(theta, Xdot, false, cache, Ydot);
}

template <class T>
void Conv1d<T>::TangentBackward(const T* theta, const Matrix<T>& X, const Matrix<T>&, const Matrix<T>& Xdot,
                                const Matrix<T>&, const Matrix<T>& Ybar, const Matrix<T>& Ydotbar,
                                LayerCache* cache, Matrix<T>* Xbar, Matrix<T>* Xdotbar, T* grad) const {
  const Index nw = s_.out_channels * s_.in_channels * s_.kernel;
  Adjoint(theta, X, Ybar, cache, Xbar, grad, grad != nullptr ? grad + nw : nullptr);
  Adjoint(theta, Xdot, Ydotbar, cache, Xdotbar, grad, nullptr);
}

// ---------------------------------------------------------------------------------------------------
// ConvTranspose1d

template <class T>
ConvTranspose1d<T>::ConvTranspose1d(const Conv1dShape& shape, InitSpec init) : s_(shape), init_(init) {
  CheckShape(s_, "ConvTranspose1d");
  if (out_length() < 1) {
    throw std::invalid_argument("ConvTranspose1d: the output would have " + std::to_string(out_length()) +
                                " steps (padding too large for the kernel)");
  }
}

template <class T>
std::vector<ParameterTensor> ConvTranspose1d<T>::parameter_tensors() const {
  const Index n = s_.in_channels * s_.out_channels * s_.kernel;
  return {{"weight", {s_.in_channels, s_.out_channels, s_.kernel}, 0}, {"bias", {s_.out_channels}, n}};
}

template <class T>
void ConvTranspose1d<T>::InitializeParameters(Rng* rng, T* theta) const {
  const Index fan_in = std::max<Index>(1, s_.in_channels * s_.kernel / s_.stride);
  InitializeWeight(init_, s_.in_channels, s_.out_channels * s_.kernel, fan_in, rng, theta);
  Eigen::Map<Vector<T>>(theta + s_.in_channels * s_.out_channels * s_.kernel, s_.out_channels).setZero();
}

template <class T>
std::unique_ptr<LayerCache> ConvTranspose1d<T>::NewCache() const {
  return std::make_unique<Conv1dCache<T>>();
}

template <class T>
void ConvTranspose1d<T>::Apply(const T* theta, const Matrix<T>& X, bool with_bias, LayerCache* cache,
                               Matrix<T>* Y) const {
  auto* c = static_cast<Conv1dCache<T>*>(cache);
  const Index ck = s_.out_channels * s_.kernel, lo = out_length(), batch = X.cols(), L = s_.length;
  // W (Cin, Cout, k) column-major: an Eigen Cin x (Cout k) matrix, column co + Cout j.
  const Eigen::Map<const Matrix<T>> W(theta, s_.in_channels, ck);
  const Eigen::Map<const Matrix<T>> x(X.data(), s_.in_channels, batch * L);
  const Eigen::Map<const Vector<T>> bias(theta + s_.in_channels * ck, s_.out_channels);
  const Windows w{s_.out_channels, lo, L, s_.kernel, s_.stride, s_.padding};
  c->cols.resize(ck, batch * L);
  Y->resize(out_rows(), batch);
  ParallelFor(NumChunks(batch, kSamplesPerTask), [&](int64_t t) {
    Index b0, b1;
    TaskSamples(t, batch, &b0, &b1);
    c->cols.middleCols(b0 * L, (b1 - b0) * L).noalias() = W.transpose() * x.middleCols(b0 * L, (b1 - b0) * L);
    Y->middleCols(b0, b1 - b0).setZero();
    ScatterAdd(w, c->cols, b0, b1, Y);
    if (with_bias) {
      Eigen::Map<Matrix<T>>(Y->data(), s_.out_channels, batch * lo).middleCols(b0 * lo, (b1 - b0) * lo).colwise() +=
          bias;
    }
  });
}

template <class T>
void ConvTranspose1d<T>::Adjoint(const T* theta, const Matrix<T>& X, const Matrix<T>& dY, LayerCache* cache,
                                 Matrix<T>* dX, T* dW, T* db) const {
  auto* c = static_cast<Conv1dCache<T>*>(cache);
  const Index ck = s_.out_channels * s_.kernel, lo = out_length(), batch = dY.cols(), L = s_.length;
  const Index cin = s_.in_channels, tasks = NumChunks(batch, kSamplesPerTask);
  const Eigen::Map<const Matrix<T>> W(theta, cin, ck);
  const Eigen::Map<const Matrix<T>> x(X.data(), cin, batch * L);
  const Eigen::Map<const Matrix<T>> dy(dY.data(), s_.out_channels, batch * lo);
  const Windows w{s_.out_channels, lo, L, s_.kernel, s_.stride, s_.padding};
  c->dcols.resize(ck, batch * L);
  if (dX != nullptr) dX->resize(in_rows(), batch);
  c->Reserve(tasks);
  ParallelFor(tasks, [&](int64_t t) {
    Index b0, b1;
    TaskSamples(t, batch, &b0, &b1);
    Gather(w, dY, b0, b1, &c->dcols);
    const auto dct = c->dcols.middleCols(b0 * L, (b1 - b0) * L);
    if (dW != nullptr) c->dw[t].noalias() = x.middleCols(b0 * L, (b1 - b0) * L) * dct.transpose();
    if (db != nullptr) c->db[t].noalias() = dy.middleCols(b0 * lo, (b1 - b0) * lo).rowwise().sum();
    if (dX != nullptr) {
      Eigen::Map<Matrix<T>>(dX->data(), cin, batch * L).middleCols(b0 * L, (b1 - b0) * L).noalias() = W * dct;
    }
  });
  for (Index t = 0; t < tasks; ++t) {
    if (dW != nullptr) Eigen::Map<Matrix<T>>(dW, cin, ck) += c->dw[t];
    if (db != nullptr) Eigen::Map<Vector<T>>(db, s_.out_channels) += c->db[t];
  }
}

template <class T>
void ConvTranspose1d<T>::Forward(const T* theta, const Matrix<T>& X, Matrix<T>* Y, LayerCache* cache,
                                 const ForwardContext&) const {
  Apply(theta, X, true, cache, Y);
}

template <class T>
void ConvTranspose1d<T>::Backward(const T* theta, const Matrix<T>& X, const Matrix<T>&, const Matrix<T>& dY,
                                  LayerCache* cache, Matrix<T>* dX, T* grad) const {
  const Index nw = s_.in_channels * s_.out_channels * s_.kernel;
  Adjoint(theta, X, dY, cache, dX, grad, grad != nullptr ? grad + nw : nullptr);
}

template <class T>
void ConvTranspose1d<T>::Tangent(const T* theta, const Matrix<T>&, const Matrix<T>&, const Matrix<T>& Xdot,
                                 LayerCache* cache, Matrix<T>* Ydot) const {
  Apply(theta, Xdot, false, cache, Ydot);
}

template <class T>
void ConvTranspose1d<T>::TangentBackward(const T* theta, const Matrix<T>& X, const Matrix<T>&,
                                         const Matrix<T>& Xdot, const Matrix<T>&, const Matrix<T>& Ybar,
                                         const Matrix<T>& Ydotbar, LayerCache* cache, Matrix<T>* Xbar,
                                         Matrix<T>* Xdotbar, T* grad) const {
  const Index nw = s_.in_channels * s_.out_channels * s_.kernel;
  Adjoint(theta, X, Ybar, cache, Xbar, grad, grad != nullptr ? grad + nw : nullptr);
  Adjoint(theta, Xdot, Ydotbar, cache, Xdotbar, grad, nullptr);
}

template class Conv1d<float>;
template class Conv1d<double>;
template class ConvTranspose1d<float>;
template class ConvTranspose1d<double>;

}  // namespace difftop::nn
