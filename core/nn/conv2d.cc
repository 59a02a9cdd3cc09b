#include "core/nn/conv2d.h"

#include <stdexcept>

#include "core/nn/init.h"

namespace difftop::nn {
namespace {

template <class T>
struct Conv2dCache : LayerCache {
  Matrix<T> cols;   // (Ho Wo) x (C k k) patches of one sample
  Matrix<T> dcols;  // adjoint of cols
};

// cols(p, j) = x[c, oy * s - pad + ky, ox * s - pad + kx] (0 outside), p = oy * Wo + ox,
// j = c + C (ky + k kx).
template <class T>
void Im2Col(const Conv2dShape& s, const T* x, Matrix<T>* cols) {
  const Index ho = s.out_height(), wo = s.out_width(), k = s.kernel, c_in = s.in_channels;
  cols->resize(ho * wo, c_in * k * k);
  for (Index kx = 0; kx < k; ++kx) {
    for (Index ky = 0; ky < k; ++ky) {
      for (Index c = 0; c < c_in; ++c) {
        T* col = cols->data() + (c + c_in * (ky + k * kx)) * ho * wo;
        const T* plane = x + c * s.in_height * s.in_width;
        for (Index oy = 0; oy < ho; ++oy) {
          const Index iy = oy * s.stride - s.padding + ky;
          T* out = col + oy * wo;
          if (iy < 0 || iy >= s.in_height) {
            std::fill(out, out + wo, T(0));
            continue;
          }
          const T* row = plane + iy * s.in_width;
          for (Index ox = 0; ox < wo; ++ox) {
            const Index ix = ox * s.stride - s.padding + kx;
            out[ox] = (ix >= 0 && ix < s.in_width) ? row[ix] : T(0);
          }
        }
      }
    }
  }
}

// The adjoint of Im2Col: dx[c, iy, ix] += dcols(p, j) for every patch entry that read it.
template <class T>
void Col2Im(const Conv2dShape& s, const Matrix<T>& dcols, T* dx) {
  const Index ho = s.out_height(), wo = s.out_width(), k = s.kernel, c_in = s.in_channels;
  for (Index kx = 0; kx < k; ++kx) {
    for (Index ky = 0; ky < k; ++ky) {
      for (Index c = 0; c < c_in; ++c) {
        const T* col = dcols.data() + (c + c_in * (ky + k * kx)) * ho * wo;
        T* plane = dx + c * s.in_height * s.in_width;
        for (Index oy = 0; oy < ho; ++oy) {
          const Index iy = oy * s.stride - s.padding + ky;
          if (iy < 0 || iy >= s.in_height) continue;
          const T* in = col + oy * wo;
          T* row = plane + iy * s.in_width;
          for (Index ox = 0; ox < wo; ++ox) {
            const Index ix = ox * s.stride - s.padding + kx;
            if (ix >= 0 && ix < s.in_width) row[ix] += in[ox];
          }
        }
      }
    }
  }
}

}  // namespace

template <class T>
Conv2d<T>::Conv2d(const Conv2dShape& shape, InitSpec init) : s_(shape), init_(init) {
  const Conv2dShape& s = s_;
  if (s.in_channels < 1 || s.in_height < 1 || s.in_width < 1 || s.out_channels < 1 || s.kernel < 1 ||
      s.stride < 1 || s.padding < 0) {
    throw std::invalid_argument("Conv2d: channels, sizes, kernel and stride must be positive, padding >= 0");
  }
  if (s.in_height + 2 * s.padding < s.kernel || s.in_width + 2 * s.padding < s.kernel) {
    throw std::invalid_argument(
        "Conv2d: kernel " + std::to_string(s.kernel) + " does not fit the padded input " +
        std::to_string(s.in_height + 2 * s.padding) + " x " + std::to_string(s.in_width + 2 * s.padding));
  }
}

template <class T>
std::vector<ParameterTensor> Conv2d<T>::parameter_tensors() const {
  const Index n = s_.out_channels * s_.in_channels * s_.kernel * s_.kernel;
  return {{"weight", {s_.out_channels, s_.in_channels, s_.kernel, s_.kernel}, 0},
          {"bias", {s_.out_channels}, n}};
}

template <class T>
void Conv2d<T>::InitializeParameters(Rng* rng, T* theta) const {
  const Index fan_in = s_.in_channels * s_.kernel * s_.kernel;
  InitializeWeight(init_, s_.out_channels, fan_in, fan_in, rng, theta);
  Eigen::Map<Vector<T>>(theta + s_.out_channels * fan_in, s_.out_channels).setZero();
}

template <class T>
std::unique_ptr<LayerCache> Conv2d<T>::NewCache() const {
  return std::make_unique<Conv2dCache<T>>();
}

template <class T>
void Conv2d<T>::Apply(const T* theta, const Matrix<T>& X, bool with_bias, LayerCache* cache,
                      Matrix<T>* Y) const {
  auto* c = static_cast<Conv2dCache<T>*>(cache);
  const Index ckk = s_.in_channels * s_.kernel * s_.kernel, hw = s_.out_height() * s_.out_width();
  const Eigen::Map<const Matrix<T>> W(theta, s_.out_channels, ckk);
  const Eigen::Map<const Vector<T>> bias(theta + s_.out_channels * ckk, s_.out_channels);
  Y->resize(out_rows(), X.cols());
  for (Index b = 0; b < X.cols(); ++b) {
    Im2Col(s_, X.col(b).data(), &c->cols);
    // Output column b viewed as (Ho Wo) x Cout: channel-major (c * Ho + y) * Wo + x.
    Eigen::Map<Matrix<T>> yb(Y->col(b).data(), hw, s_.out_channels);
    yb.noalias() = c->cols * W.transpose();
    if (with_bias) yb.rowwise() += bias.transpose();
  }
}

template <class T>
void Conv2d<T>::Adjoint(const T* theta, const Matrix<T>& X, const Matrix<T>& dY, LayerCache* cache,
                        Matrix<T>* dX, T* dW, T* db) const {
  auto* c = static_cast<Conv2dCache<T>*>(cache);
  const Index ckk = s_.in_channels * s_.kernel * s_.kernel, hw = s_.out_height() * s_.out_width();
  const Eigen::Map<const Matrix<T>> W(theta, s_.out_channels, ckk);
  if (dX != nullptr) dX->setZero(in_rows(), X.cols());
  for (Index b = 0; b < X.cols(); ++b) {
    const Eigen::Map<const Matrix<T>> dyb(dY.col(b).data(), hw, s_.out_channels);
    if (dW != nullptr) {
      Im2Col(s_, X.col(b).data(), &c->cols);
      Eigen::Map<Matrix<T>>(dW, s_.out_channels, ckk).noalias() += dyb.transpose() * c->cols;
    }
    if (db != nullptr) Eigen::Map<Vector<T>>(db, s_.out_channels) += dyb.colwise().sum().transpose();
    if (dX != nullptr) {
      c->dcols.resize(hw, ckk);
      c->dcols.noalias() = dyb * W;
      Col2Im(s_, c->dcols, dX->col(b).data());
    }
  }
}

template <class T>
void Conv2d<T>::Forward(const T* theta, const Matrix<T>& X, Matrix<T>* Y, LayerCache* cache,
                        const ForwardContext&) const {
  Apply(theta, X, true, cache, Y);
}

template <class T>
void Conv2d<T>::Backward(const T* theta, const Matrix<T>& X, const Matrix<T>&, const Matrix<T>& dY,
                         LayerCache* cache, Matrix<T>* dX, T* grad) const {
  const Index nw = s_.out_channels * s_.in_channels * s_.kernel * s_.kernel;
  Adjoint(theta, X, dY, cache, dX, grad, grad != nullptr ? grad + nw : nullptr);
}

template <class T>
void Conv2d<T>::Tangent(const T* theta, const Matrix<T>&, const Matrix<T>&, const Matrix<T>& Xdot,
                        LayerCache* cache, Matrix<T>* Ydot) const {
  Apply(theta, Xdot, false, cache, Ydot);
}

template <class T>
void Conv2d<T>::TangentBackward(const T* theta, const Matrix<T>& X, const Matrix<T>&, const Matrix<T>& Xdot,
                                const Matrix<T>&, const Matrix<T>& Ybar, const Matrix<T>& Ydotbar,
                                LayerCache* cache, Matrix<T>* Xbar, Matrix<T>* Xdotbar, T* grad) const {
  // Y = conv(X) + b, Ydot = conv(Xdot): the weight gradient collects both, the bias only Ybar's.
  const Index nw = s_.out_channels * s_.in_channels * s_.kernel * s_.kernel;
  Adjoint(theta, X, Ybar, cache, Xbar, grad, grad != nullptr ? grad + nw : nullptr);
  Adjoint(theta, Xdot, Ydotbar, cache, Xdotbar, grad, nullptr);
}

template class Conv2d<float>;
template class Conv2d<double>;

}  // namespace difftop::nn
