#include "core/nn/gru.h"

#include <cmath>
#include <stdexcept>
#include <utility>

namespace difftop::nn {
namespace {

template <class T>
struct GruCache : LayerCache {
  Matrix<T> gi;               // W_ih X + b_ih, 3H x (B L)
  Matrix<T> h, r, z, n, ghn;  // per step, H x (B L); ghn = W_hn h_{t-1} + b_hn
  Matrix<T> gh;               // 3H x B scratch
  Matrix<T> zero;             // H x B zeros (h_{-1})
  Matrix<T> dh, dh_next, dgh, dgi;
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
  c->gi.resize(3 * H, cols);
  c->gi.colwise() = b_ih;
  c->gi.noalias() += W_ih * X;
  for (Matrix<T>* m : {&c->h, &c->r, &c->z, &c->n, &c->ghn}) m->resize(H, cols);
  c->gh.resize(3 * H, batch);
  c->zero.setZero(H, batch);
  for (Index t = 0; t < L; ++t) {
    const ConstStrided<T> h_prev = t == 0 ? AsStrided<T>(c->zero) : StepOf<T>(std::as_const(c->h), t - 1, L);
    c->gh.colwise() = b_hh;
    if (t > 0) c->gh.noalias() += W_hh * h_prev;
    const ConstStrided<T> gi = StepOf<T>(std::as_const(c->gi), t, L);
    Strided<T> r = StepOf<T>(c->r, t, L), z = StepOf<T>(c->z, t, L), n = StepOf<T>(c->n, t, L);
    Strided<T> ghn = StepOf<T>(c->ghn, t, L), h = StepOf<T>(c->h, t, L);
    r.array() = (T(1) + (-(gi.topRows(H) + c->gh.topRows(H))).array().exp()).inverse();
    z.array() = (T(1) + (-(gi.middleRows(H, H) + c->gh.middleRows(H, H))).array().exp()).inverse();
    ghn = c->gh.bottomRows(H);
    n.array() = (gi.bottomRows(H).array() + r.array() * ghn.array()).tanh();
    h.array() = (T(1) - z.array()) * n.array() + z.array() * h_prev.array();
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
  for (Index t = L; t-- > 0;) {
    if (s_.return_sequence) {
      c->dh += StepOf<T>(dY, t, L);
    } else if (t == L - 1) {
      c->dh += dY;
    }
    const ConstStrided<T> h_prev = t == 0 ? AsStrided<T>(c->zero) : StepOf<T>(std::as_const(c->h), t - 1, L);
    const ConstStrided<T> r = StepOf<T>(std::as_const(c->r), t, L), z = StepOf<T>(std::as_const(c->z), t, L);
    const ConstStrided<T> n = StepOf<T>(std::as_const(c->n), t, L),
                          ghn = StepOf<T>(std::as_const(c->ghn), t, L);
    Strided<T> dgi = StepOf<T>(c->dgi, t, L);
    const auto dh = c->dh.array();
    // d(pre-activation of n) = dh (1 - z) (1 - n^2); it reaches W_hn h + b_hn through r.
    dgi.bottomRows(H).array() = dh * (T(1) - z.array()) * (T(1) - n.array().square());
    c->dgh.bottomRows(H).array() = dgi.bottomRows(H).array() * r.array();
    dgi.topRows(H).array() = dgi.bottomRows(H).array() * ghn.array() * r.array() * (T(1) - r.array());
    dgi.middleRows(H, H).array() = dh * (h_prev.array() - n.array()) * z.array() * (T(1) - z.array());
    c->dgh.topRows(2 * H) = dgi.topRows(2 * H);
    if (grad != nullptr) {
      Eigen::Map<Vector<T>>(grad + 3 * H * (in + H + 1), 3 * H) += c->dgh.rowwise().sum();
      if (t > 0) Eigen::Map<Matrix<T>>(grad + 3 * H * in, 3 * H, H).noalias() += c->dgh * h_prev.transpose();
    }
    c->dh_next.noalias() = W_hh.transpose() * c->dgh;
    c->dh_next.array() += dh * z.array();
    c->dh.swap(c->dh_next);
  }
  if (grad != nullptr) {
    Eigen::Map<Matrix<T>>(grad, 3 * H, in).noalias() += c->dgi * X.transpose();
    Eigen::Map<Vector<T>>(grad + 3 * H * (in + H), 3 * H) += c->dgi.rowwise().sum();
  }
  if (dX != nullptr) {
    dX->resize(in, cols);
    dX->noalias() = W_ih.transpose() * c->dgi;
  }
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
