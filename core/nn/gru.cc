#include "core/nn/gru.h"

#include <cmath>
#include <stdexcept>
#include <utility>
#include <vector>

#include "core/nn/chunked.h"
#include "core/nn/packed_matrix.h"

namespace difftop::nn {
namespace {

template <class T>
struct GruCache : LayerCache {
  Matrix<T> gi;               // W_ih X + b_ih, 3H x (B L)
  Matrix<T> h, r, z, n, ghn;  // per step, H x (B L); ghn = W_hn h_{t-1} + b_hn
  Matrix<T> gh;               // 3H x B scratch
  Matrix<T> zero;             // H x B zeros (h_{-1})
  Matrix<T> dh, dh_next, dgh, dgi;  // dgh: 3H x B, the recurrent gates' gradients of one step
  Matrix<T> dghn, h_prev;           // H x (B L): d(W_hn h + b_hn) and h_{t-1} of every step
  // Per unit task u (RowChunkSize(H, ...) units each): rows u of W_hr, W_hz, W_hn (packed_hh[3u + g]),
  // packed once per Forward for the L - 1 recurrent products, and columns u of W_hh, transposed
  // (packed_hh_t[u]), packed once per Backward.
  std::vector<PackedMatrix<T>> packed_hh, packed_hh_t;
  Matrix<T> gidot, ghdot, hdot, hdot_next, rdot, zdot, ndot;
  Matrix<T> dr, dz, dn, omz, hmn;  // per-step r', z', tanh', 1 - z, h_{t-1} - n (H x B)
};

template <class T>
using Strided = Eigen::Map<Matrix<T>, 0, Eigen::OuterStride<>>;
template <class T>
using ConstStrided = Eigen::Map<const Matrix<T>, 0, Eigen::OuterStride<>>;

// Step t of every sample of a (rows x B L) matrix in sample-major layout: columns b L + t.
template <class T>
Strided<T> StepOf(Matrix<T>& m, Index t, Index seq_len) {
  return Strided<T>(m.data() + t * m.rows(), m.rows(), m.cols() / seq_len,
                    Eigen::OuterStride<>(m.rows() * seq_len));
}
template <class T>
ConstStrided<T> StepOf(const Matrix<T>& m, Index t, Index seq_len) {
  return ConstStrided<T>(m.data() + t * m.rows(), m.rows(), m.cols() / seq_len,
                         Eigen::OuterStride<>(m.rows() * seq_len));
}

template <class T>
ConstStrided<T> AsStrided(const Matrix<T>& m) {
  return ConstStrided<T>(m.data(), m.rows(), m.cols(), Eigen::OuterStride<>(m.rows()));
}

}  // namespace

template <class T>
Gru<T>::Gru(const GruShape& shape) : s_(shape) {
  if (s_.input_dim < 1 || s_.hidden_dim < 1 || s_.seq_len < 1) {
    throw std::invalid_argument("Gru: input_dim, hidden_dim and seq_len must be positive");
  }
}

template <class T>
Index Gru<T>::OutputCols(Index in_cols) const {
  if (in_cols < s_.seq_len || in_cols % s_.seq_len != 0) {
    throw std::invalid_argument("Gru: input columns (" + std::to_string(in_cols) +
                                ") must be a positive multiple of seq_len " + std::to_string(s_.seq_len));
  }
  return s_.return_sequence ? in_cols : in_cols / s_.seq_len;
}

template <class T>
std::vector<ParameterTensor> Gru<T>::parameter_tensors() const {
  const Index h3 = 3 * s_.hidden_dim, in = s_.input_dim, h = s_.hidden_dim;
  return {{"weight_ih", {h3, in}, 0},
          {"weight_hh", {h3, h}, h3 * in},
          {"bias_ih", {h3}, h3 * (in + h)},
          {"bias_hh", {h3}, h3 * (in + h) + h3}};
}

template <class T>
void Gru<T>::InitializeParameters(Rng* rng, T* theta) const {
  const double bound = 1.0 / std::sqrt(static_cast<double>(s_.hidden_dim));
  const Index n = 3 * s_.hidden_dim * (s_.input_dim + s_.hidden_dim + 2);
  for (Index i = 0; i < n; ++i) theta[i] = static_cast<T>(rng->Uniform(-bound, bound));
}

template <class T>
std::unique_ptr<LayerCache> Gru<T>::NewCache() const {
  return std::make_unique<GruCache<T>>();
}

template <class T>
void Gru<T>::Forward(const T* theta, const Matrix<T>& X, Matrix<T>* Y, LayerCache* cache,
                     const ForwardContext&) const {
  auto* c = static_cast<GruCache<T>*>(cache);
  const Index H = s_.hidden_dim, L = s_.seq_len, in = s_.input_dim, cols = X.cols(), batch = cols / L;
  const Eigen::Map<const Matrix<T>> W_ih(theta, 3 * H, in), W_hh(theta + 3 * H * in, 3 * H, H);
  const Eigen::Map<const Vector<T>> b_ih(theta + 3 * H * (in + H), 3 * H),
      b_hh(theta + 3 * H * (in + H + 1), 3 * H);
  // The input gates of every step at once.
  c->gi.resize(3 * H, cols);
  ForColumnChunks(cols, 3 * H * in * cols, [&](Index c0, Index n) {
    auto gi = c->gi.middleCols(c0, n);
    gi.colwise() = b_ih;
    gi.noalias() += W_ih * X.middleCols(c0, n);
  });
  for (Matrix<T>* m : {&c->h, &c->r, &c->z, &c->n, &c->ghn}) m->resize(H, cols);
  c->gh.resize(3 * H, batch);
  c->zero.setZero(H, batch);
  const Index work = 3 * H * H * batch, units = RowChunkSize(H, work);
  c->packed_hh.resize(3 * NumChunks(H, units));
  for (Index t = 0; t < L; ++t) {
    const ConstStrided<T> h_prev = t == 0 ? AsStrided<T>(c->zero) : StepOf<T>(std::as_const(c->h), t - 1, L);
    const ConstStrided<T> gi = StepOf<T>(std::as_const(c->gi), t, L);
    Strided<T> r = StepOf<T>(c->r, t, L), z = StepOf<T>(c->z, t, L), n = StepOf<T>(c->n, t, L);
    Strided<T> ghn = StepOf<T>(c->ghn, t, L), h = StepOf<T>(c->h, t, L);
    // Hidden units in tasks: units u0 .. u0 + m - 1 need rows u0 + g H of the recurrent gates (g = r, z, n).
    ForRowChunks(H, work, [&](Index u0, Index m) {
      for (Index g = 0; g < 3; ++g) {
        auto gh = c->gh.middleRows(g * H + u0, m);
        gh.colwise() = b_hh.segment(g * H + u0, m);
        if (t == 0) continue;
        PackedMatrix<T>& w = c->packed_hh[3 * (u0 / units) + g];
        if (t == 1) w.Pack(W_hh.data() + g * H + u0, m, H, 3 * H);
        w.MultiplyAdd(h_prev, gh.data(), gh.outerStride());
      }
      const auto gir = gi.middleRows(u0, m), giz = gi.middleRows(H + u0, m), gin = gi.middleRows(2 * H + u0, m);
      auto ru = r.middleRows(u0, m), zu = z.middleRows(u0, m), nu = n.middleRows(u0, m);
      ru.array() = (T(1) + (-(gir + c->gh.middleRows(u0, m))).array().exp()).inverse();
      zu.array() = (T(1) + (-(giz + c->gh.middleRows(H + u0, m))).array().exp()).inverse();
      ghn.middleRows(u0, m) = c->gh.middleRows(2 * H + u0, m);
      nu.array() = (gin.array() + ru.array() * ghn.middleRows(u0, m).array()).tanh();
      h.middleRows(u0, m).array() =
          (T(1) - zu.array()) * nu.array() + zu.array() * h_prev.middleRows(u0, m).array();
    });
  }
  if (s_.return_sequence) {
    *Y = c->h;
  } else {
    Y->resize(H, batch);
    *Y = StepOf<T>(std::as_const(c->h), L - 1, L);
  }
}

template <class T>
void Gru<T>::Backward(const T* theta, const Matrix<T>& X, const Matrix<T>&, const Matrix<T>& dY,
                      LayerCache* cache, Matrix<T>* dX, T* grad) const {
  auto* c = static_cast<GruCache<T>*>(cache);
  const Index H = s_.hidden_dim, L = s_.seq_len, in = s_.input_dim, cols = X.cols(), batch = cols / L;
  const Eigen::Map<const Matrix<T>> W_ih(theta, 3 * H, in), W_hh(theta + 3 * H * in, 3 * H, H);
  c->dh.setZero(H, batch);
  c->dh_next.resize(H, batch);
  c->dgh.resize(3 * H, batch);
  c->dgi.resize(3 * H, cols);
  c->dghn.resize(H, cols);
  c->packed_hh_t.resize(NumChunks(H, RowChunkSize(H, 3 * H * H * batch)));
  for (Index t = L; t-- > 0;) {
    if (s_.return_sequence) {
      c->dh += StepOf<T>(dY, t, L);
    } else if (t == L - 1) {
      c->dh += dY;
    }
    BackwardStep(W_hh, t, c);
  }
  if (grad != nullptr) AccumulateWeightGradients(X, c, grad);
  if (dX != nullptr) {
    dX->resize(in, cols);
    ForColumnChunks(cols, 3 * H * in * cols, [&](Index c0, Index n) {
      dX->middleCols(c0, n).noalias() = W_ih.transpose() * c->dgi.middleCols(c0, n);
    });
  }
}

template <class T>
void Gru<T>::BackwardStep(const Eigen::Map<const Matrix<T>>& W_hh, Index t, LayerCache* cache) const {
  auto* c = static_cast<GruCache<T>*>(cache);
  const Index H = s_.hidden_dim, L = s_.seq_len, batch = c->dh.cols();
  const ConstStrided<T> h_prev = t == 0 ? AsStrided<T>(c->zero) : StepOf<T>(std::as_const(c->h), t - 1, L);
  const ConstStrided<T> r = StepOf<T>(std::as_const(c->r), t, L), z = StepOf<T>(std::as_const(c->z), t, L);
  const ConstStrided<T> n = StepOf<T>(std::as_const(c->n), t, L), ghn = StepOf<T>(std::as_const(c->ghn), t, L);
  Strided<T> dgi = StepOf<T>(c->dgi, t, L), dghn = StepOf<T>(c->dghn, t, L);
  const Index work = 3 * H * H * batch;
  // Gate gradients of units u0 .. u0 + m - 1 (rows u0 + g H of dgi and dgh).
  ForRowChunks(H, work, [&](Index u0, Index m) {
    const auto dh = c->dh.middleRows(u0, m).array();
    const auto ru = r.middleRows(u0, m).array(), zu = z.middleRows(u0, m).array();
    const auto nu = n.middleRows(u0, m).array();
    auto dgn = dgi.middleRows(2 * H + u0, m);
    // d(pre-activation of n) = dh (1 - z) (1 - n^2); it reaches W_hn h + b_hn through r.
    dgn.array() = dh * (T(1) - zu) * (T(1) - nu.square());
    dghn.middleRows(u0, m).array() = dgn.array() * ru;
    dgi.middleRows(u0, m).array() = dgn.array() * ghn.middleRows(u0, m).array() * ru * (T(1) - ru);
    dgi.middleRows(H + u0, m).array() = dh * (h_prev.middleRows(u0, m).array() - nu) * zu * (T(1) - zu);
    for (Index g = 0; g < 2; ++g) c->dgh.middleRows(g * H + u0, m) = dgi.middleRows(g * H + u0, m);
    c->dgh.middleRows(2 * H + u0, m) = dghn.middleRows(u0, m);
  });
  // dh_{t-1} = W_hh^T dgh + dh z, by units.
  const Index units = RowChunkSize(H, work);
  ForRowChunks(H, work, [&](Index u0, Index m) {
    auto next = c->dh_next.middleRows(u0, m);
    PackedMatrix<T>& w = c->packed_hh_t[u0 / units];
    if (t == s_.seq_len - 1) w.PackTransposed(W_hh.data() + u0 * 3 * H, 3 * H, m, 3 * H);
    next.array() = c->dh.middleRows(u0, m).array() * z.middleRows(u0, m).array();
    w.MultiplyAdd(c->dgh, next.data(), next.outerStride());
  });
  c->dh.swap(c->dh_next);
}

template <class T>
void Gru<T>::AccumulateWeightGradients(const Matrix<T>& X, LayerCache* cache, T* grad) const {
  auto* c = static_cast<GruCache<T>*>(cache);
  const Index H = s_.hidden_dim, L = s_.seq_len, in = s_.input_dim, cols = X.cols();
  // h_{t-1} of every column (0 at t = 0), so that dW_hh is one product over all steps.
  c->h_prev.resize(H, cols);
  for (Index j = 0; j < cols; ++j) {
    if (j % L == 0) {
      c->h_prev.col(j).setZero();
    } else {
      c->h_prev.col(j) = c->h.col(j - 1);
    }
  }
  Eigen::Map<Matrix<T>> dW_ih(grad, 3 * H, in), dW_hh(grad + 3 * H * in, 3 * H, H);
  Eigen::Map<Vector<T>> db_ih(grad + 3 * H * (in + H), 3 * H), db_hh(grad + 3 * H * (in + H + 1), 3 * H);
  ForRowChunks(3 * H, 3 * H * in * cols, [&](Index r0, Index m) {
    dW_ih.middleRows(r0, m).noalias() += c->dgi.middleRows(r0, m) * X.transpose();
    db_ih.segment(r0, m) += c->dgi.middleRows(r0, m).rowwise().sum();
  }, kWeightGradientTasks);
  // The recurrent gates' gradients: rows r, z of dgi, and dghn for n (the two parts in separate tasks).
  ForRowChunks(2 * H, 2 * H * H * cols, [&](Index r0, Index m) {
    dW_hh.middleRows(r0, m).noalias() += c->dgi.middleRows(r0, m) * c->h_prev.transpose();
    db_hh.segment(r0, m) += c->dgi.middleRows(r0, m).rowwise().sum();
  }, kWeightGradientTasks);
  ForRowChunks(H, H * H * cols, [&](Index r0, Index m) {
    dW_hh.middleRows(2 * H + r0, m).noalias() += c->dghn.middleRows(r0, m) * c->h_prev.transpose();
    db_hh.segment(2 * H + r0, m) += c->dghn.middleRows(r0, m).rowwise().sum();
  }, kWeightGradientTasks);
}

template <class T>
void Gru<T>::Tangent(const T* theta, const Matrix<T>& X, const Matrix<T>&, const Matrix<T>& Xdot,
                     LayerCache* cache, Matrix<T>* Ydot) const {
  auto* c = static_cast<GruCache<T>*>(cache);
  const Index H = s_.hidden_dim, L = s_.seq_len, in = s_.input_dim, batch = X.cols() / L;
  const Index K = Xdot.cols() / X.cols();
  const Eigen::Map<const Matrix<T>> W_ih(theta, 3 * H, in), W_hh(theta + 3 * H * in, 3 * H, H);
  c->gidot.resize(3 * H, Xdot.cols());
  c->gidot.noalias() = W_ih * Xdot;
  c->hdot.setZero(H, batch * K);
  c->hdot_next.resize(H, batch * K);
  c->ghdot.resize(3 * H, batch * K);
  for (Matrix<T>* m : {&c->rdot, &c->zdot, &c->ndot}) m->resize(H, K);
  for (Matrix<T>* m : {&c->dr, &c->dz, &c->dn, &c->omz, &c->hmn}) m->resize(H, batch);
  if (s_.return_sequence) Ydot->resize(H, Xdot.cols());
  for (Index t = 0; t < L; ++t) {
    if (t == 0) {
      c->ghdot.setZero();
    } else {
      c->ghdot.noalias() = W_hh * c->hdot;
    }
    // Primal factors of step t as plain H x B matrices (their columns broadcast over the K tangents).
    const ConstStrided<T> r = StepOf<T>(std::as_const(c->r), t, L), z = StepOf<T>(std::as_const(c->z), t, L);
    const ConstStrided<T> n = StepOf<T>(std::as_const(c->n), t, L);
    const ConstStrided<T> h_prev = t == 0 ? AsStrided<T>(c->zero) : StepOf<T>(std::as_const(c->h), t - 1, L);
    c->dr.array() = r.array() * (T(1) - r.array());
    c->dz.array() = z.array() * (T(1) - z.array());
    c->dn.array() = T(1) - n.array().square();
    c->omz.array() = T(1) - z.array();
    c->hmn = h_prev - n;
    for (Index b = 0; b < batch; ++b) {
      const Index col = b * L + t;
      const auto gid = c->gidot.middleCols(col * K, K);
      const auto ghd = c->ghdot.middleCols(b * K, K);
      c->rdot.array() = (gid.topRows(H) + ghd.topRows(H)).array().colwise() * c->dr.col(b).array();
      c->zdot.array() =
          (gid.middleRows(H, H) + ghd.middleRows(H, H)).array().colwise() * c->dz.col(b).array();
      c->ndot.array() = gid.bottomRows(H).array() + c->rdot.array().colwise() * c->ghn.col(col).array() +
                        ghd.bottomRows(H).array().colwise() * c->r.col(col).array();
      c->ndot.array().colwise() *= c->dn.col(b).array();
      c->hdot_next.middleCols(b * K, K).array() =
          c->zdot.array().colwise() * c->hmn.col(b).array() +
          c->ndot.array().colwise() * c->omz.col(b).array() +
          c->hdot.middleCols(b * K, K).array().colwise() * c->z.col(col).array();
      if (s_.return_sequence) Ydot->middleCols(col * K, K) = c->hdot_next.middleCols(b * K, K);
    }
    c->hdot.swap(c->hdot_next);
  }
  if (!s_.return_sequence) *Ydot = c->hdot;
}

template class Gru<float>;
template class Gru<double>;

}  // namespace difftop::nn
