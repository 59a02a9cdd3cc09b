#include "core/nn/conv2d.h"

#include <algorithm>
#include <stdexcept>
#include <vector>

#include "core/nn/init.h"
#include "core/parallel.h"

namespace difftop::nn {
namespace {

// Samples per task of ParallelFor (core/parallel.h): fixed, so the tasks' boundaries and the order in which
// the weight gradient's partial sums are added do not depend on the thread count.
constexpr Index kSamplesPerTask = 8;

template <class T>
struct Conv2dCache : LayerCache {
  // One set per task (buffers are reused; sized on the first call at a batch size).
  std::vector<Matrix<T>> cols;   // (Ho Wo) x (C k k) patches of one sample
  std::vector<Matrix<T>> dcols;  // adjoint of cols
  std::vector<Matrix<T>> dw;     // Cout x (C k k) partial weight gradient of the task's samples
  std::vector<Vector<T>> db;     // Cout partial bias gradient
  void Reserve(Index tasks) {
    if (static_cast<Index>(cols.size()) >= tasks) return;
    cols.resize(tasks);
    dcols.resize(tasks);
    dw.resize(tasks);
    db.resize(tasks);
  }
};

// The output columns ox whose input column ix = ox s - pad + kx lies in [0, W): [*lo, *hi).
inline void ValidRange(Index pad_minus_k, Index stride, Index in_size, Index out_size, Index* lo, Index* hi) {
  // ix = ox s - pad_minus_k >= 0  <=>  ox >= ceil(pad_minus_k / s); ix <= W - 1  <=>  ox <= (W - 1 + pmk) / s.
  const Index first = pad_minus_k <= 0 ? 0 : (pad_minus_k + stride - 1) / stride;
  const Index last = in_size - 1 + pad_minus_k < 0 ? -1 : (in_size - 1 + pad_minus_k) / stride;
  *lo = std::min(first, out_size);
  *hi = std::max(*lo, std::min(last + 1, out_size));
}

// cols(p, j) = x[c, oy * s - pad + ky, ox * s - pad + kx] (0 outside), p = oy * Wo + ox,
// j = c + C (ky + k kx).
template <class T>
void Im2Col(const Conv2dShape& s, const T* x, Matrix<T>* cols) {
  const Index ho = s.out_height(), wo = s.out_width(), k = s.kernel, c_in = s.in_channels, st = s.stride;
  cols->resize(ho * wo, c_in * k * k);
  for (Index kx = 0; kx < k; ++kx) {
    Index lo, hi;
    ValidRange(s.padding - kx, st, s.in_width, wo, &lo, &hi);
    for (Index ky = 0; ky < k; ++ky) {
      for (Index c = 0; c < c_in; ++c) {
        T* col = cols->data() + (c + c_in * (ky + k * kx)) * ho * wo;
        const T* plane = x + c * s.in_height * s.in_width;
        for (Index oy = 0; oy < ho; ++oy) {
          const Index iy = oy * st - s.padding + ky;
          T* out = col + oy * wo;
          if (iy < 0 || iy >= s.in_height) {
            std::fill(out, out + wo, T(0));
            continue;
          }
          const T* row = plane + iy * s.in_width;
          const Index off = kx - s.padding;  // ix = ox s + off, in [0, W) for ox in [lo, hi)
          std::fill(out, out + lo, T(0));
          if (st == 1) {
            // An Eigen copy (vectorized inline): std::copy of rows this short spent more in memmove's call.
            Eigen::Map<Vector<T>>(out + lo, hi - lo) = Eigen::Map<const Vector<T>>(row + lo + off, hi - lo);
          } else {
            for (Index ox = lo; ox < hi; ++ox) out[ox] = row[ox * st + off];
          }
          std::fill(out + hi, out + wo, T(0));
        }
      }
    }
  }
}

// The adjoint of Im2Col: dx[c, iy, ix] += dcols(p, j) for every patch entry that read it.
template <class T>
void Col2Im(const Conv2dShape& s, const Matrix<T>& dcols, T* dx) {
  const Index ho = s.out_height(), wo = s.out_width(), k = s.kernel, c_in = s.in_channels, st = s.stride;
  for (Index kx = 0; kx < k; ++kx) {
    Index lo, hi;
    ValidRange(s.padding - kx, st, s.in_width, wo, &lo, &hi);
    for (Index ky = 0; ky < k; ++ky) {
      for (Index c = 0; c < c_in; ++c) {
        const T* col = dcols.data() + (c + c_in * (ky + k * kx)) * ho * wo;
        T* plane = dx + c * s.in_height * s.in_width;
        for (Index oy = 0; oy < ho; ++oy) {
          const Index iy = oy * st - s.padding + ky;
          if (iy < 0 || iy >= s.in_height) continue;
          const T* in = col + oy * wo;
          T* row = plane + iy * s.in_width;
          const Index off = kx - s.padding;
          if (st == 1) {
            Eigen::Map<Vector<T>>(row + lo + off, hi - lo) += Eigen::Map<const Vector<T>>(in + lo, hi - lo);
          } else {
            for (Index ox = lo; ox < hi; ++ox) row[ox * st + off] += in[ox];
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
  const Index batch = X.cols(), tasks = NumChunks(batch, kSamplesPerTask);
  Y->resize(out_rows(), batch);
  c->Reserve(tasks);
  ParallelFor(tasks, [&](int64_t t) {
    Matrix<T>& cols = c->cols[t];
    for (Index b = ChunkBegin(t, kSamplesPerTask); b < ChunkEnd(t, batch, kSamplesPerTask); ++b) {
      Im2Col(s_, X.col(b).data(), &cols);
      // Output column b viewed as (Ho Wo) x Cout: channel-major (c * Ho + y) * Wo + x.
      Eigen::Map<Matrix<T>> yb(Y->col(b).data(), hw, s_.out_channels);
      if (with_bias) {
        yb.rowwise() = bias.transpose();
        yb.noalias() += cols * W.transpose();
      } else {
        yb.noalias() = cols * W.transpose();
      }
    }
  });
}

template <class T>
void Conv2d<T>::Adjoint(const T* theta, const Matrix<T>& X, const Matrix<T>& dY, LayerCache* cache,
                        Matrix<T>* dX, T* dW, T* db) const {
  auto* c = static_cast<Conv2dCache<T>*>(cache);
  const Index ckk = s_.in_channels * s_.kernel * s_.kernel, hw = s_.out_height() * s_.out_width();
  const Index cout = s_.out_channels, batch = X.cols(), tasks = NumChunks(batch, kSamplesPerTask);
  const Eigen::Map<const Matrix<T>> W(theta, cout, ckk);
  if (dX != nullptr) dX->resize(in_rows(), batch);
  c->Reserve(tasks);
  ParallelFor(tasks, [&](int64_t t) {
    if (dW != nullptr) c->dw[t].setZero(cout, ckk);
    if (db != nullptr) c->db[t].setZero(cout);
    for (Index b = ChunkBegin(t, kSamplesPerTask); b < ChunkEnd(t, batch, kSamplesPerTask); ++b) {
      const Eigen::Map<const Matrix<T>> dyb(dY.col(b).data(), hw, cout);
      if (dW != nullptr) {
        Im2Col(s_, X.col(b).data(), &c->cols[t]);
        c->dw[t].noalias() += dyb.transpose() * c->cols[t];
      }
      if (db != nullptr) c->db[t] += dyb.colwise().sum().transpose();
      if (dX != nullptr) {
        c->dcols[t].resize(hw, ckk);
        c->dcols[t].noalias() = dyb * W;
        dX->col(b).setZero();
        Col2Im(s_, c->dcols[t], dX->col(b).data());
      }
    }
  });
  // The tasks' partial sums, added in task order (the same for every thread count).
  for (Index t = 0; t < tasks; ++t) {
    if (dW != nullptr) Eigen::Map<Matrix<T>>(dW, cout, ckk) += c->dw[t];
    if (db != nullptr) Eigen::Map<Vector<T>>(db, cout) += c->db[t];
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
