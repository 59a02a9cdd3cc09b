#include "core/nn/conv2d.h"

#include <algorithm>
#include <stdexcept>
#include <vector>

#include "core/nn/init.h"
#include "core/parallel.h"
#include "core/sanitizers.h"

// The masked AVX-512 row copy below reads (masked-off) lanes past a row's end, which AddressSanitizer may
// count as an out-of-bounds access: sanitizer builds use the portable copy.
#if defined(__AVX512F__) && !defined(DIFFTOP_ASAN)
#define DIFFTOP_CONV2D_AVX512 1
#include <immintrin.h>
#endif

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
  std::vector<Matrix<T>> wide;   // stride 1, no padding: a sample's output (or its adjoint) in wide rows
  std::vector<Vector<T>> masked;  // BackwardRelu: a sample's output adjoint masked by the ReLU
  std::vector<Matrix<T>> dw;     // Cout x (C k k) partial weight gradient of the task's samples
  std::vector<Vector<T>> db;     // Cout partial bias gradient
  void Reserve(Index tasks) {
    if (static_cast<Index>(cols.size()) >= tasks) return;
    cols.resize(tasks);
    dcols.resize(tasks);
    wide.resize(tasks);
    masked.resize(tasks);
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

// dst[i] = src[i] (Add: +=) for i < n: the rows of im2col / col2im are short (Wo = 35..41 floats), so the tail
// is done with one masked AVX-512 operation instead of a scalar loop (Eigen) or a memmove call.
template <bool Add, class T>
inline void CopyRow(const T* src, T* dst, Index n) {
  if constexpr (Add) {
    Eigen::Map<Vector<T>>(dst, n) += Eigen::Map<const Vector<T>>(src, n);
  } else {
    Eigen::Map<Vector<T>>(dst, n) = Eigen::Map<const Vector<T>>(src, n);
  }
}

#if defined(DIFFTOP_CONV2D_AVX512)
template <bool Add>
inline void CopyRow(const float* src, float* dst, Index n) {
  Index i = 0;
  for (; i + 16 <= n; i += 16) {
    __m512 v = _mm512_loadu_ps(src + i);
    if constexpr (Add) v = _mm512_add_ps(v, _mm512_loadu_ps(dst + i));
    _mm512_storeu_ps(dst + i, v);
  }
  if (i < n) {
    const __mmask16 m = static_cast<__mmask16>((1u << (n - i)) - 1);
    __m512 v = _mm512_maskz_loadu_ps(m, src + i);
    if constexpr (Add) v = _mm512_add_ps(v, _mm512_maskz_loadu_ps(m, dst + i));
    _mm512_mask_storeu_ps(dst + i, m, v);
  }
}
#endif

// Output rows [oy0, oy1) of one sample into the (oy1 - oy0) Wo x (C k k) column-major matrix at `cols`:
// cols(p, j) = x[c, oy * s - pad + ky, ox * s - pad + kx] (0 outside), p = (oy - oy0) * Wo + ox,
// j = c + C (ky + k kx).
template <class T>
void Im2Col(const Conv2dShape& s, const T* x, Index oy0, Index oy1, T* cols) {
  const Index wo = s.out_width(), k = s.kernel, c_in = s.in_channels, st = s.stride, rows = (oy1 - oy0) * wo;
  for (Index kx = 0; kx < k; ++kx) {
    Index lo, hi;
    ValidRange(s.padding - kx, st, s.in_width, wo, &lo, &hi);
    for (Index ky = 0; ky < k; ++ky) {
      for (Index c = 0; c < c_in; ++c) {
        T* col = cols + (c + c_in * (ky + k * kx)) * rows;
        const T* plane = x + c * s.in_height * s.in_width;
        for (Index oy = oy0; oy < oy1; ++oy) {
          const Index iy = oy * st - s.padding + ky;
          T* out = col + (oy - oy0) * wo;
          if (iy < 0 || iy >= s.in_height) {
            std::fill(out, out + wo, T(0));
            continue;
          }
          const T* row = plane + iy * s.in_width;
          const Index off = kx - s.padding;  // ix = ox s + off, in [0, W) for ox in [lo, hi)
          std::fill(out, out + lo, T(0));
          if (st == 1) {
            CopyRow<false>(row + lo + off, out + lo, hi - lo);
          } else {
            for (Index ox = lo; ox < hi; ++ox) out[ox] = row[ox * st + off];
          }
          std::fill(out + hi, out + wo, T(0));
        }
      }
    }
  }
}

// The adjoint of Im2Col (the same rows): dx[c, iy, ix] += dcols(p, j) for every patch entry that read it.
template <class T>
void Col2Im(const Conv2dShape& s, const T* dcols, Index oy0, Index oy1, T* dx) {
  const Index wo = s.out_width(), k = s.kernel, c_in = s.in_channels, st = s.stride, rows = (oy1 - oy0) * wo;
  for (Index kx = 0; kx < k; ++kx) {
    Index lo, hi;
    ValidRange(s.padding - kx, st, s.in_width, wo, &lo, &hi);
    for (Index ky = 0; ky < k; ++ky) {
      for (Index c = 0; c < c_in; ++c) {
        const T* col = dcols + (c + c_in * (ky + k * kx)) * rows;
        T* plane = dx + c * s.in_height * s.in_width;
        for (Index oy = oy0; oy < oy1; ++oy) {
          const Index iy = oy * st - s.padding + ky;
          if (iy < 0 || iy >= s.in_height) continue;
          const T* in = col + (oy - oy0) * wo;
          T* row = plane + iy * s.in_width;
          const Index off = kx - s.padding;
          if (st == 1) {
            CopyRow<true>(in + lo, row + lo + off, hi - lo);
          } else {
            for (Index ox = lo; ox < hi; ++ox) row[ox * st + off] += in[ox];
          }
        }
      }
    }
  }
}

// Stride 1 without padding (every image encoder layer after the first): the convolution is computed in "wide"
// rows, one per input position (oy, ox) with ox < W rather than ox < Wo, q = (oy - oy0) W + ox < WideRows.
// Then the input of kernel tap (ky, kx) for all wide rows and channels is a strided view of the sample's
// planes, X_(ky,kx)(q, c) = x[c, oy0 + ky, kx + q] (row-major over the plane; outer stride H W), and
//   out = sum over the k^2 taps of X_(ky,kx) W_(ky,kx)^T          (W_(ky,kx): the Cout x C slice of the tap)
//   dW_(ky,kx) += dy^T X_(ky,kx),   dX_(ky,kx) += dy W_(ky,kx)      (dX_(ky,kx): the same view of dx)
// are k^2 GEMMs each that Eigen packs straight from the input: no im2col / col2im copy. Rows with ox >= Wo
// are not output pixels: their products are computed and dropped (W / Wo - 1, about 5%, more multiply-adds at
// W = 41), and their adjoints are zero.
inline bool UsesWideRows(const Conv2dShape& s) { return s.stride == 1 && s.padding == 0; }

// The last wide row of a block is its last output pixel, so no view reads past the end of a plane.
inline Index WideRows(const Conv2dShape& s, Index oy0, Index oy1) {
  return (oy1 - oy0 - 1) * s.in_width + s.out_width();
}

template <class T>
using StridedMap = Eigen::Map<Matrix<T>, 0, Eigen::OuterStride<>>;
template <class T>
using ConstStridedMap = Eigen::Map<const Matrix<T>, 0, Eigen::OuterStride<>>;

// f(tap view offset, weight column of the tap) for the k^2 taps, in the order of the weight's columns.
template <class F>
void ForEachTap(const Conv2dShape& s, Index oy0, F&& f) {
  for (Index kx = 0; kx < s.kernel; ++kx) {
    for (Index ky = 0; ky < s.kernel; ++ky) f((oy0 + ky) * s.in_width + kx, s.in_channels * (ky + s.kernel * kx));
  }
}

// out (WideRows x Cout) = the block's wide-row outputs, without bias.
template <class T>
void ShiftedForward(const Conv2dShape& s, const Eigen::Map<const Matrix<T>>& W, const T* x, Index oy0, Index oy1,
                    Eigen::Map<Matrix<T>>* out) {
  const Index rows = WideRows(s, oy0, oy1), c_in = s.in_channels, plane = s.in_height * s.in_width;
  bool first = true;
  ForEachTap(s, oy0, [&](Index offset, Index col) {
    const ConstStridedMap<T> xs(x + offset, rows, c_in, Eigen::OuterStride<>(plane));
    if (first) {
      out->noalias() = xs * W.middleCols(col, c_in).transpose();
    } else {
      out->noalias() += xs * W.middleCols(col, c_in).transpose();
    }
    first = false;
  });
}

// dw += the block's weight gradient for wide-row adjoints dy (WideRows x Cout, zero at the dropped rows).
template <class T>
void ShiftedWeightGradient(const Conv2dShape& s, const Eigen::Map<Matrix<T>>& dy, const T* x, Index oy0, Index oy1,
                           Matrix<T>* dw) {
  const Index rows = WideRows(s, oy0, oy1), c_in = s.in_channels, plane = s.in_height * s.in_width;
  ForEachTap(s, oy0, [&](Index offset, Index col) {
    const ConstStridedMap<T> xs(x + offset, rows, c_in, Eigen::OuterStride<>(plane));
    dw->middleCols(col, c_in).noalias() += dy.transpose() * xs;
  });
}

// dx += the block's input gradient for wide-row adjoints dy.
template <class T>
void ShiftedInputGradient(const Conv2dShape& s, const Eigen::Map<const Matrix<T>>& W, const Eigen::Map<Matrix<T>>& dy,
                          Index oy0, Index oy1, T* dx) {
  const Index rows = WideRows(s, oy0, oy1), c_in = s.in_channels, plane = s.in_height * s.in_width;
  ForEachTap(s, oy0, [&](Index offset, Index col) {
    StridedMap<T> dxs(dx + offset, rows, c_in, Eigen::OuterStride<>(plane));
    dxs.noalias() += dy * W.middleCols(col, c_in);
  });
}

// Output pixels of wide rows: y(p, o) = wide(q, o) + bias(o) for p = oy Wo + ox, q = (oy - oy0) W + ox, ox < Wo
// (`bias` null: none). y is the sample's (Ho Wo) x Cout output, wide the block's WideRows x Cout.
template <class T>
void WideToOutput(const Conv2dShape& s, const T* wide, const T* bias, Index oy0, Index oy1, T* y) {
  const Index w = s.in_width, wo = s.out_width(), hw = s.out_height() * wo, rows = WideRows(s, oy0, oy1);
  for (Index o = 0; o < s.out_channels; ++o) {
    const T b = bias != nullptr ? bias[o] : T(0);
    for (Index oy = oy0; oy < oy1; ++oy) {
      Eigen::Map<Vector<T>>(y + o * hw + oy * wo, wo) =
          Eigen::Map<const Vector<T>>(wide + o * rows + (oy - oy0) * w, wo).array() + b;
    }
  }
}

// The adjoint's wide rows: wide(q, o) = dy(p, o) for output pixels, 0 for the rows with ox >= Wo.
template <class T>
void OutputToWide(const Conv2dShape& s, const T* dy, Index oy0, Index oy1, T* wide) {
  const Index w = s.in_width, wo = s.out_width(), hw = s.out_height() * wo, rows = WideRows(s, oy0, oy1);
  for (Index o = 0; o < s.out_channels; ++o) {
    for (Index oy = oy0; oy < oy1; ++oy) {
      T* dst = wide + o * rows + (oy - oy0) * w;
      std::copy_n(dy + o * hw + oy * wo, wo, dst);
      if (oy + 1 < oy1) std::fill(dst + wo, dst + w, T(0));
    }
  }
}

// Output rows per im2col block: about 384 output pixels, so a block of patches (384 x C k k, 440 KB at
// C k k = 288) and its packed copy stay in L2 between im2col and the GEMM that reads them.
// In wide rows (no patches stored) the block is the whole sample: its wide output (Ho W x Cout, 200 KB at
// Cout = 32, W = 41) stays in L2.
inline Index RowsPerBlock(const Conv2dShape& s) {
  if (UsesWideRows(s)) return s.out_height();
  return std::min(s.out_height(), std::max<Index>(1, 384 / s.out_width()));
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
void Conv2d<T>::Apply(const T* theta, const Matrix<T>& X, bool with_bias, LayerCache* cache, Matrix<T>* Y,
                      Matrix<T>* Yrelu) const {
  auto* c = static_cast<Conv2dCache<T>*>(cache);
  const Index ckk = s_.in_channels * s_.kernel * s_.kernel, hw = s_.out_height() * s_.out_width();
  const Eigen::Map<const Matrix<T>> W(theta, s_.out_channels, ckk);
  const Eigen::Map<const Vector<T>> bias(theta + s_.out_channels * ckk, s_.out_channels);
  const Index batch = X.cols(), tasks = NumChunks(batch, kSamplesPerTask);
  const Index ho = s_.out_height(), wo = s_.out_width(), block = RowsPerBlock(s_);
  Y->resize(out_rows(), batch);
  if (Yrelu != nullptr) Yrelu->resize(out_rows(), batch);
  c->Reserve(tasks);
  const bool wide = UsesWideRows(s_);
  ParallelFor(tasks, [&](int64_t t) {
    if (wide) {
      c->wide[t].resize(WideRows(s_, 0, block), s_.out_channels);
    } else {
      c->cols[t].resize(block * wo, ckk);  // the largest block; a shorter last block uses its front
    }
    for (Index b = ChunkBegin(t, kSamplesPerTask); b < ChunkEnd(t, batch, kSamplesPerTask); ++b) {
      // Output column b viewed as (Ho Wo) x Cout: channel-major (c * Ho + y) * Wo + x.
      Eigen::Map<Matrix<T>> yb(Y->col(b).data(), hw, s_.out_channels);
      for (Index oy0 = 0; oy0 < ho; oy0 += block) {
        const Index oy1 = std::min(ho, oy0 + block);
        if (wide) {
          const Index rows = WideRows(s_, oy0, oy1);
          Eigen::Map<Matrix<T>> out(c->wide[t].data(), rows, s_.out_channels);
          ShiftedForward(s_, W, X.col(b).data(), oy0, oy1, &out);
          WideToOutput(s_, out.data(), with_bias ? bias.data() : nullptr, oy0, oy1, yb.data());
          continue;
        }
        Eigen::Map<Matrix<T>> cols(c->cols[t].data(), (oy1 - oy0) * wo, ckk);
        Im2Col(s_, X.col(b).data(), oy0, oy1, cols.data());
        auto y = yb.middleRows(oy0 * wo, (oy1 - oy0) * wo);
        if (with_bias) {
          y.rowwise() = bias.transpose();
          y.noalias() += cols * W.transpose();
        } else {
          y.noalias() = cols * W.transpose();
        }
      }
      if (Yrelu != nullptr) Yrelu->col(b) = Y->col(b).cwiseMax(T(0));
    }
  });
}

template <class T>
void Conv2d<T>::Adjoint(const T* theta, const Matrix<T>& X, const Matrix<T>& dY, LayerCache* cache,
                        Matrix<T>* dX, T* dW, T* db, const Matrix<T>* relu_out) const {
  auto* c = static_cast<Conv2dCache<T>*>(cache);
  const Index ckk = s_.in_channels * s_.kernel * s_.kernel, hw = s_.out_height() * s_.out_width();
  const Index cout = s_.out_channels, batch = X.cols(), tasks = NumChunks(batch, kSamplesPerTask);
  const Index ho = s_.out_height(), wo = s_.out_width(), block = RowsPerBlock(s_);
  const Eigen::Map<const Matrix<T>> W(theta, cout, ckk);
  if (dX != nullptr) dX->resize(in_rows(), batch);
  c->Reserve(tasks);
  const bool wide = UsesWideRows(s_);
  ParallelFor(tasks, [&](int64_t t) {
    if (dW != nullptr) c->dw[t].setZero(cout, ckk);
    if (wide) {
      c->wide[t].resize(WideRows(s_, 0, block), cout);
    } else {
      if (dW != nullptr) c->cols[t].resize(block * wo, ckk);  // the largest block (see Apply)
      if (dX != nullptr) c->dcols[t].resize(block * wo, ckk);
    }
    if (db != nullptr) c->db[t].setZero(cout);
    for (Index b = ChunkBegin(t, kSamplesPerTask); b < ChunkEnd(t, batch, kSamplesPerTask); ++b) {
      const T* dy_data = dY.col(b).data();
      if (relu_out != nullptr) {
        c->masked[t] = (relu_out->col(b).array() > T(0)).select(dY.col(b), T(0));
        dy_data = c->masked[t].data();
      }
      const Eigen::Map<const Matrix<T>> dyb(dy_data, hw, cout);
      if (db != nullptr) c->db[t] += dyb.colwise().sum().transpose();
      if (dX != nullptr) dX->col(b).setZero();
      for (Index oy0 = 0; oy0 < ho; oy0 += block) {
        const Index oy1 = std::min(ho, oy0 + block);
        if (wide) {
          const Index rows = WideRows(s_, oy0, oy1);
          Eigen::Map<Matrix<T>> dy(c->wide[t].data(), rows, cout);
          OutputToWide(s_, dyb.data(), oy0, oy1, dy.data());
          if (dW != nullptr) ShiftedWeightGradient(s_, dy, X.col(b).data(), oy0, oy1, &c->dw[t]);
          if (dX != nullptr) ShiftedInputGradient(s_, W, dy, oy0, oy1, dX->col(b).data());
          continue;
        }
        const auto dy = dyb.middleRows(oy0 * wo, (oy1 - oy0) * wo);
        if (dW != nullptr) {
          Eigen::Map<Matrix<T>> cols(c->cols[t].data(), (oy1 - oy0) * wo, ckk);
          Im2Col(s_, X.col(b).data(), oy0, oy1, cols.data());
          c->dw[t].noalias() += dy.transpose() * cols;
        }
        if (dX != nullptr) {
          Eigen::Map<Matrix<T>> dcols(c->dcols[t].data(), (oy1 - oy0) * wo, ckk);
          dcols.noalias() = dy * W;
          Col2Im(s_, dcols.data(), oy0, oy1, dX->col(b).data());
        }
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
void Conv2d<T>::ForwardRelu(const T* theta, const Matrix<T>& X, Matrix<T>* Y, Matrix<T>* Yrelu,
                            LayerCache* cache) const {
  Apply(theta, X, true, cache, Y, Yrelu);
}

template <class T>
void Conv2d<T>::BackwardRelu(const T* theta, const Matrix<T>& X, const Matrix<T>& Yrelu, const Matrix<T>& dYrelu,
                             LayerCache* cache, Matrix<T>* dX, T* grad) const {
  const Index nw = s_.out_channels * s_.in_channels * s_.kernel * s_.kernel;
  Adjoint(theta, X, dYrelu, cache, dX, grad, grad != nullptr ? grad + nw : nullptr, &Yrelu);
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
