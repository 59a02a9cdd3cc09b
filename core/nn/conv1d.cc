#include "core/nn/conv1d.h"

#include <algorithm>
#include <stdexcept>

#include "core/nn/init.h"

namespace difftop::nn {
namespace {

template <class T>
struct Conv1dCache : LayerCache {
  Matrix<T> cols;   // (C k) x (B n) patches
  Matrix<T> dcols;  // their adjoint
};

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

template <class T>
void Gather(const Windows& w, const Matrix<T>& x, Matrix<T>* cols) {
  const Index batch = x.cols(), c = w.channels;
  cols->resize(c * w.kernel, batch * w.n);
  for (Index b = 0; b < batch; ++b) {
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
template <class T>
void ScatterAdd(const Windows& w, const Matrix<T>& cols, Matrix<T>* x) {
  const Index batch = x->cols(), c = w.channels;
  for (Index b = 0; b < batch; ++b) {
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
  Y->resize(out_rows(), batch);
  // Output column b (time-major, Lo x Cout) is columns b Lo .. b Lo + Lo - 1 of a Cout x (B Lo) matrix.
  Eigen::Map<Matrix<T>> y(Y->data(), s_.out_channels, batch * lo);
  if (s_.kernel == 1 && s_.stride == 1 && s_.padding == 0) {
    y.noalias() = W * Eigen::Map<const Matrix<T>>(X.data(), s_.in_channels, batch * s_.length);
  } else {
    Gather(Windows{s_.in_channels, s_.length, lo, s_.kernel, s_.stride, s_.padding}, X, &c->cols);
    y.noalias() = W * c->cols;
  }
  if (with_bias) y.colwise() += Eigen::Map<const Vector<T>>(theta + s_.out_channels * ck, s_.out_channels);
}

template <class T>
void Conv1d<T>::Adjoint(const T* theta, const Matrix<T>& X, const Matrix<T>& dY, LayerCache* cache,
                        Matrix<T>* dX, T* dW, T* db) const {
  auto* c = static_cast<Conv1dCache<T>*>(cache);
  const Index ck = s_.in_channels * s_.kernel, lo = out_length(), batch = dY.cols();
  const Eigen::Map<const Matrix<T>> W(theta, s_.out_channels, ck);
  const Eigen::Map<const Matrix<T>> dy(dY.data(), s_.out_channels, batch * lo);
  const bool pointwise = s_.kernel == 1 && s_.stride == 1 && s_.padding == 0;
  const Windows w{s_.in_channels, s_.length, lo, s_.kernel, s_.stride, s_.padding};
  if (dW != nullptr) {
    Eigen::Map<Matrix<T>> dw(dW, s_.out_channels, ck);
    if (pointwise) {
      dw.noalias() +=
          dy * Eigen::Map<const Matrix<T>>(X.data(), s_.in_channels, batch * s_.length).transpose();
    } else {
      Gather(w, X, &c->cols);
      dw.noalias() += dy * c->cols.transpose();
    }
  }
  if (db != nullptr) Eigen::Map<Vector<T>>(db, s_.out_channels) += dy.rowwise().sum();
  if (dX == nullptr) return;
  dX->resize(in_rows(), batch);
  if (pointwise) {
    Eigen::Map<Matrix<T>>(dX->data(), s_.in_channels, batch * s_.length).noalias() = W.transpose() * dy;
    return;
  }
  c->dcols.resize(ck, batch * lo);
  c->dcols.noalias() = W.transpose() * dy;
  dX->setZero();
  ScatterAdd(w, c->dcols, dX);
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
  const Index ck = s_.out_channels * s_.kernel, lo = out_length(), batch = X.cols();
  // W (Cin, Cout, k) column-major: an Eigen Cin x (Cout k) matrix, column co + Cout j.
  const Eigen::Map<const Matrix<T>> W(theta, s_.in_channels, ck);
  c->cols.resize(ck, batch * s_.length);
  c->cols.noalias() =
      W.transpose() * Eigen::Map<const Matrix<T>>(X.data(), s_.in_channels, batch * s_.length);
  Y->setZero(out_rows(), batch);
  ScatterAdd(Windows{s_.out_channels, lo, s_.length, s_.kernel, s_.stride, s_.padding}, c->cols, Y);
  if (with_bias) {
    Eigen::Map<Matrix<T>>(Y->data(), s_.out_channels, batch * lo).colwise() +=
        Eigen::Map<const Vector<T>>(theta + s_.in_channels * ck, s_.out_channels);
  }
}

template <class T>
void ConvTranspose1d<T>::Adjoint(const T* theta, const Matrix<T>& X, const Matrix<T>& dY, LayerCache* cache,
                                 Matrix<T>* dX, T* dW, T* db) const {
  auto* c = static_cast<Conv1dCache<T>*>(cache);
  const Index ck = s_.out_channels * s_.kernel, lo = out_length(), batch = dY.cols();
  const Eigen::Map<const Matrix<T>> W(theta, s_.in_channels, ck);
  Gather(Windows{s_.out_channels, lo, s_.length, s_.kernel, s_.stride, s_.padding}, dY, &c->dcols);
  if (dW != nullptr) {
    Eigen::Map<Matrix<T>>(dW, s_.in_channels, ck).noalias() +=
        Eigen::Map<const Matrix<T>>(X.data(), s_.in_channels, batch * s_.length) * c->dcols.transpose();
  }
  if (db != nullptr) {
    Eigen::Map<Vector<T>>(db, s_.out_channels) +=
        Eigen::Map<const Matrix<T>>(dY.data(), s_.out_channels, batch * lo).rowwise().sum();
  }
  if (dX != nullptr) {
    dX->resize(in_rows(), batch);
    Eigen::Map<Matrix<T>>(dX->data(), s_.in_channels, batch * s_.length).noalias() = W * c->dcols;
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
