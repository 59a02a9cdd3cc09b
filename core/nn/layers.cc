#include "core/nn/layers.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "core/errors.h"
#include "core/nn/chunked.h"
#include "core/nn/init.h"

namespace difftop::nn {

// ---------------------------------------------------------------------------------------------------
// Layer

std::vector<ParameterTensor> PrefixedTensors(const std::string& prefix, std::vector<ParameterTensor> tensors,
                                             Index offset) {
  for (ParameterTensor& t : tensors) {
    t.name = prefix + "." + t.name;
    t.offset += offset;
  }
  return tensors;
}

Index ParameterTensor::size() const {
  Index n = 1;
  for (int64_t d : shape) n *= static_cast<Index>(d);
  return n;
}

std::string ShapeString(const std::vector<int64_t>& shape) {
  std::string out = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) out += (i ? ", " : "") + std::to_string(shape[i]);
  if (shape.size() == 1) out += ",";
  return out + ")";
}

template <class T>
Index Layer<T>::num_parameters() const {
  Index n = 0;
  for (const ParameterTensor& t : parameter_tensors()) n += t.size();
  return n;
}

template <class T>
void Layer<T>::TangentBackward(const T*, const Matrix<T>&, const Matrix<T>&, const Matrix<T>&,
                               const Matrix<T>&, const Matrix<T>&, const Matrix<T>&, LayerCache*, Matrix<T>*,
                               Matrix<T>*, T*) const {
  throw std::logic_error(type_name() + " does not implement TangentBackward");
}

namespace {

// out.col(b * K + k) = d.col(b) .* xdot.col(b * K + k), K = xdot.cols() / d.cols().
template <class T>
void BroadcastMultiply(const Matrix<T>& d, const Matrix<T>& xdot, Matrix<T>* out) {
  const Index batch = d.cols();
  const Index k = xdot.cols() / batch;
  out->resize(xdot.rows(), xdot.cols());
  if (k == 1) {
    out->array() = d.array() * xdot.array();
    return;
  }
  for (Index b = 0; b < batch; ++b) {
    out->middleCols(b * k, k).array() = xdot.middleCols(b * k, k).array().colwise() * d.col(b).array();
  }
}

template <class T>
using ConstMap = Eigen::Map<const Matrix<T>>;
template <class T>
using ConstVecMap = Eigen::Map<const Vector<T>>;
template <class T>
using MatMap = Eigen::Map<Matrix<T>>;
template <class T>
using VecMap = Eigen::Map<Vector<T>>;

}  // namespace

// ---------------------------------------------------------------------------------------------------
// Linear

template <class T>
Linear<T>::Linear(Index in, Index out, InitSpec init) : in_(in), out_(out), init_(init) {
  if (in < 1 || out < 1) {
    throw std::invalid_argument("Linear: dimensions must be positive, got in = " + std::to_string(in) +
                                ", out = " + std::to_string(out));
  }
}

template <class T>
std::vector<ParameterTensor> Linear<T>::parameter_tensors() const {
  return {{"weight", {out_, in_}, 0}, {"bias", {out_}, out_ * in_}};
}

template <class T>
void Linear<T>::InitializeParameters(Rng* rng, T* theta) const {
  InitializeWeight(init_, out_, in_, in_, rng, theta);
  VecMap<T>(theta + out_ * in_, out_).setZero();
}

template <class T>
void Linear<T>::Forward(const T* theta, const Matrix<T>& X, Matrix<T>* Y, LayerCache*,
                        const ForwardContext&) const {
  const ConstMap<T> W(theta, out_, in_);
  const ConstVecMap<T> b(theta + out_ * in_, out_);
  Y->resize(out_, X.cols());
  ForColumnChunks(X.cols(), out_ * in_ * X.cols(), [&](Index c0, Index n) {
    auto y = Y->middleCols(c0, n);
    y.colwise() = b;
    y.noalias() += W * X.middleCols(c0, n);  // Eigen switches to GEMV at batch 1
  });
}

template <class T>
void Linear<T>::PackWeight(const T* theta, PackedMatrix<T>* packed) const {
  packed->Pack(theta, out_, in_);
}

template <class T>
void Linear<T>::ForwardPacked(const T* theta, const PackedMatrix<T>& packed, const Matrix<T>& X,
                              Matrix<T>* Y) const {
  Y->resize(out_, X.cols());
  Y->colwise() = ConstVecMap<T>(theta + out_ * in_, out_);
  packed.MultiplyAdd(X, Y);
}

template <class T>
void Linear<T>::ForwardShared(const T* theta, const Matrix<T>& S, const Matrix<T>& O, Index group,
                              Matrix<T>* Y, Matrix<T>* shared) const {
  const Index s = S.rows(), groups = S.cols(), cols = O.cols();
  if (s < 0 || s > in_ || O.rows() != in_ - s || group < 1 || cols != groups * group) {
    throw std::invalid_argument("Linear::ForwardShared: expected S (s x G) and O ((" + std::to_string(in_) +
                                " - s) x (G group)) with group >= 1, got S " + std::to_string(S.rows()) + " x " +
                                std::to_string(S.cols()) + ", O " + std::to_string(O.rows()) + " x " +
                                std::to_string(O.cols()) + ", group " + std::to_string(group));
  }
  const ConstMap<T> W(theta, out_, in_);
  const ConstVecMap<T> b(theta + out_ * in_, out_);
  shared->resize(out_, groups);
  ForColumnChunks(groups, out_ * s * groups, [&](Index g0, Index n) {
    auto h = shared->middleCols(g0, n);
    h.colwise() = b;
    h.noalias() += W.leftCols(s) * S.middleCols(g0, n);
  });
  // Each column chunk: the shared part broadcast over its columns, then the own rows' product added.
  Y->resize(out_, cols);
  ForColumnChunks(cols, out_ * (in_ - s) * cols, [&](Index c0, Index n) {
    for (Index c = c0; c < c0 + n; ++c) Y->col(c) = shared->col(c / group);
    Y->middleCols(c0, n).noalias() += W.rightCols(in_ - s) * O.middleCols(c0, n);
  });
}

template <class T>
void Linear<T>::BackwardShared(const T* theta, const Matrix<T>& S, const Matrix<T>& O, Index group,
                               const Matrix<T>& dY, Matrix<T>* dS, Matrix<T>* dO, T* grad,
                               Matrix<T>* dy_sum) const {
  const Index s = S.rows(), groups = S.cols(), cols = O.cols();
  if (dY.rows() != out_ || dY.cols() != cols || cols != groups * group || O.rows() != in_ - s) {
    throw std::invalid_argument("Linear::BackwardShared: dY must be " + std::to_string(out_) + " x " +
                                std::to_string(cols) + " and the inputs those of ForwardShared");
  }
  const ConstMap<T> W(theta, out_, in_);
  dy_sum->resize(out_, groups);
  // Rows in tasks (each row's sums and dot products are its own): the group sums, then the weight gradient.
  ForRowChunks(out_, out_ * in_ * cols, [&](Index r0, Index n) {
    auto sum = dy_sum->middleRows(r0, n);
    for (Index g = 0; g < groups; ++g) sum.col(g) = dY.block(r0, g * group, n, group).rowwise().sum();
    if (grad == nullptr) return;
    MatMap<T> dW(grad, out_, in_);
    dW.block(r0, 0, n, s).noalias() += sum * S.transpose();
    dW.block(r0, s, n, in_ - s).noalias() += dY.middleRows(r0, n) * O.transpose();
    VecMap<T>(grad + out_ * in_, out_).segment(r0, n) += sum.rowwise().sum();
  }, kWeightGradientTasks);
  if (dS != nullptr) dS->noalias() = W.leftCols(s).transpose() * *dy_sum;
  if (dO != nullptr) {
    dO->resize(in_ - s, cols);
    ForColumnChunks(cols, out_ * (in_ - s) * cols, [&](Index c0, Index n) {
      dO->middleCols(c0, n).noalias() = W.rightCols(in_ - s).transpose() * dY.middleCols(c0, n);
    });
  }
}

template <class T>
void Linear<T>::Backward(const T* theta, const Matrix<T>& X, const Matrix<T>&, const Matrix<T>& dY,
                         LayerCache*, Matrix<T>* dX, T* grad) const {
  if (grad != nullptr) {
    MatMap<T> dW(grad, out_, in_);
    VecMap<T> db(grad + out_ * in_, out_);
    if (X.cols() == 1) {
      dW.noalias() += dY.col(0) * X.col(0).transpose();  // rank-1 update, not a depth-1 GEMM
      db += dY.col(0);
    } else {
      // Rows of dW (and db) in tasks: each output row's gradient is its own dot products over the batch.
      ForRowChunks(out_, out_ * in_ * X.cols(), [&](Index r0, Index n) {
        dW.middleRows(r0, n).noalias() += dY.middleRows(r0, n) * X.transpose();
        db.segment(r0, n) += dY.middleRows(r0, n).rowwise().sum();
      }, kWeightGradientTasks);
    }
  }
  if (dX != nullptr) {
    const ConstMap<T> W(theta, out_, in_);
    dX->resize(in_, dY.cols());
    ForColumnChunks(dY.cols(), out_ * in_ * dY.cols(), [&](Index c0, Index n) {
      dX->middleCols(c0, n).noalias() = W.transpose() * dY.middleCols(c0, n);
    });
  }
}

template <class T>
void Linear<T>::Tangent(const T* theta, const Matrix<T>&, const Matrix<T>&, const Matrix<T>& Xdot,
                        LayerCache*, Matrix<T>* Ydot) const {
  const ConstMap<T> W(theta, out_, in_);
  Ydot->resize(out_, Xdot.cols());
  Ydot->noalias() = W * Xdot;
}

template <class T>
void Linear<T>::TangentBackward(const T* theta, const Matrix<T>& X, const Matrix<T>&, const Matrix<T>& Xdot,
                                const Matrix<T>&, const Matrix<T>& Ybar, const Matrix<T>& Ydotbar,
                                LayerCache*, Matrix<T>* Xbar, Matrix<T>* Xdotbar, T* grad) const {
  // Y = W X + b, Ydot = W Xdot: dS/dW = Ybar X^T + Ydotbar Xdot^T, dS/db = Ybar 1.
  const ConstMap<T> W(theta, out_, in_);
  if (X.cols() == 1 && grad != nullptr && Xbar != nullptr && Xdotbar != nullptr) {
    // One column (the implicit backward's case): one pass over W and dW instead of four (two rank-1
    // updates and two GEMVs); each column of W is read once for both dot products.
    MatMap<T> dW(grad, out_, in_);
    VecMap<T>(grad + out_ * in_, out_) += Ybar.col(0);
    Xbar->resize(in_, 1);
    Xdotbar->resize(in_, 1);
    for (Index j = 0; j < in_; ++j) {
      dW.col(j) += X(j, 0) * Ybar.col(0) + Xdot(j, 0) * Ydotbar.col(0);
      (*Xbar)(j, 0) = W.col(j).dot(Ybar.col(0));
      (*Xdotbar)(j, 0) = W.col(j).dot(Ydotbar.col(0));
    }
    return;
  }
  if (grad != nullptr) {
    MatMap<T> dW(grad, out_, in_);
    VecMap<T> db(grad + out_ * in_, out_);
    if (X.cols() == 1) {
      dW.noalias() += Ybar.col(0) * X.col(0).transpose();
      dW.noalias() += Ydotbar.col(0) * Xdot.col(0).transpose();
      db += Ybar.col(0);
    } else {
      dW.noalias() += Ybar * X.transpose();
      dW.noalias() += Ydotbar * Xdot.transpose();
      db += Ybar.rowwise().sum();
    }
  }
  if (Xbar != nullptr) {
    Xbar->resize(in_, Ybar.cols());
    Xbar->noalias() = W.transpose() * Ybar;
  }
  if (Xdotbar != nullptr) {
    Xdotbar->resize(in_, Ydotbar.cols());
    Xdotbar->noalias() = W.transpose() * Ydotbar;
  }
}

// ---------------------------------------------------------------------------------------------------
// Activations

const char* ActivationName(Activation a) { return EnumName(a); }

double InitGain(Activation a) {
  switch (a) {
    case Activation::kTanh:
      return 5.0 / 3.0;
    case Activation::kIdentity:
      return 1.0;
    default:
      return std::sqrt(2.0);
  }
}

namespace {

template <class T>
struct ActivationCache : LayerCache {
  Matrix<T> e;   // Mish: exp(min(x, 20))
  Matrix<T> d;   // y'(x) at the last Tangent
  Matrix<T> dd;  // y''(x) (scratch of TangentBackward)
};

// Mish pieces from e = exp(min(x, 20)): t = tanh(softplus(x)) = n / (n + 2) with n = e (e + 2) (exact
// for x <= 20; above, t = 1 to working precision), s = sigmoid(x) = e / (1 + e).
template <class T, class XType, class EType, class DType>
void MishDerivative(const XType& X, const EType& e, DType&& d) {
  const auto n = e.array() * (e.array() + T(2));
  const auto t = n / (n + T(2));
  const auto s = e.array() / (e.array() + T(1));
  d.array() = t + X.array() * (T(1) - t * t) * s;
}

template <class T>
void MishSecondDerivative(const Matrix<T>& X, const Matrix<T>& e, Matrix<T>* dd) {
  const auto n = e.array() * (e.array() + T(2));
  const auto t = n / (n + T(2));
  const auto s = e.array() / (e.array() + T(1));
  // y'' = (1 - t^2) s (2 + x (1 - s - 2 t s))
  dd->array() = (T(1) - t * t) * s * (T(2) + X.array() * (T(1) - s - T(2) * t * s));
}

}  // namespace

template <class T>
ActivationLayer<T>::ActivationLayer(Activation kind, Index dim) : kind_(kind), dim_(dim) {
  if (dim < 1) throw std::invalid_argument("activation: dimension must be positive");
}

template <class T>
std::unique_ptr<LayerCache> ActivationLayer<T>::NewCache() const {
  return std::make_unique<ActivationCache<T>>();
}

// Elementwise passes over a batch run in column tasks (core/nn/chunked.h), an element costing about this
// many multiply-adds.
constexpr Index kElementWork = 4;

template <class T>
void ActivationLayer<T>::Forward(const T*, const Matrix<T>& X, Matrix<T>* Y, LayerCache* cache,
                                 const ForwardContext&) const {
  Y->resize(X.rows(), X.cols());
  Matrix<T>& e = static_cast<ActivationCache<T>*>(cache)->e;
  if (kind_ == Activation::kMish) e.resize(X.rows(), X.cols());
  ForColumnChunks(X.cols(), kElementWork * X.size(), [&](Index c0, Index cols) {
    const auto x = X.middleCols(c0, cols).array();
    auto y = Y->middleCols(c0, cols).array();
    switch (kind_) {
      case Activation::kIdentity:
        y = x;
        break;
      case Activation::kReLU:
        y = x.max(T(0));
        break;
      case Activation::kELU:
        // max(x, 0) + exp(min(x, 0)) - 1: vectorized (Eigen's select and expm1 are not), exact for x > 0.
        y = x.max(T(0)) + (x.min(T(0)).exp() - T(1));
        break;
      case Activation::kMish: {
        auto ex = e.middleCols(c0, cols).array();
        ex = x.min(T(20)).exp();
        const auto n = ex * (ex + T(2));
        y = x * n / (n + T(2));
        break;
      }
      case Activation::kTanh:
        y = x.tanh();
        break;
    }
  });
}

template <class T>
void ActivationLayer<T>::Backward(const T*, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& dY,
                                  LayerCache* cache, Matrix<T>* dX, T*) const {
  if (dX == nullptr) return;
  dX->resize(X.rows(), X.cols());
  const Matrix<T>& e = static_cast<ActivationCache<T>*>(cache)->e;
  ForColumnChunks(X.cols(), kElementWork * X.size(), [&](Index c0, Index cols) {
    const auto dy = dY.middleCols(c0, cols).array();
    auto dx = dX->middleCols(c0, cols);
    switch (kind_) {
      case Activation::kIdentity:
        dx = dY.middleCols(c0, cols);
        break;
      case Activation::kReLU:
        dx.array() = (X.middleCols(c0, cols).array() > T(0)).select(dy, T(0));
        break;
      case Activation::kELU:
        // 1 for x > 0, exp(x) = y + 1 otherwise
        dx.array() = dy * (Y.middleCols(c0, cols).array().min(T(0)) + T(1));
        break;
      case Activation::kMish:
        MishDerivative<T>(X.middleCols(c0, cols), e.middleCols(c0, cols), dx);
        dx.array() *= dy;
        break;
      case Activation::kTanh:
        dx.array() = dy * (T(1) - Y.middleCols(c0, cols).array().square());
        break;
    }
  });
}

template <class T>
void ActivationLayer<T>::Tangent(const T*, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& Xdot,
                                 LayerCache* cache, Matrix<T>* Ydot) const {
  auto* c = static_cast<ActivationCache<T>*>(cache);
  Matrix<T>& d = c->d;
  d.resize(X.rows(), X.cols());
  switch (kind_) {
    case Activation::kIdentity:
      d.setOnes();
      break;
    case Activation::kReLU:
      d.array() = (X.array() > T(0)).template cast<T>();
      break;
    case Activation::kELU:
      d.array() = Y.array().min(T(0)) + T(1);
      break;
    case Activation::kMish:
      MishDerivative<T>(X, c->e, d);
      break;
    case Activation::kTanh:
      d.array() = T(1) - Y.array().square();
      break;
  }
  BroadcastMultiply(d, Xdot, Ydot);
}

template <class T>
void ActivationLayer<T>::TangentBackward(const T*, const Matrix<T>& X, const Matrix<T>& Y,
                                         const Matrix<T>& Xdot, const Matrix<T>&, const Matrix<T>& Ybar,
                                         const Matrix<T>& Ydotbar, LayerCache* cache, Matrix<T>* Xbar,
                                         Matrix<T>* Xdotbar, T*) const {
  // y = s(x), ydot = s'(x) xdot: xbar = s'(x) ybar + s''(x) xdot ydotbar, xdotbar = s'(x) ydotbar.
  auto* c = static_cast<ActivationCache<T>*>(cache);
  const Matrix<T>& d = c->d;
  if (Xdotbar != nullptr) {
    Xdotbar->resize(X.rows(), X.cols());
    Xdotbar->array() = d.array() * Ydotbar.array();
  }
  if (Xbar == nullptr) return;
  Xbar->resize(X.rows(), X.cols());
  Matrix<T>& dd = c->dd;
  switch (kind_) {
    case Activation::kIdentity:
    case Activation::kReLU:
      Xbar->array() = d.array() * Ybar.array();
      return;
    case Activation::kELU:
      dd.resize(X.rows(), X.cols());
      dd.array() = (X.array() > T(0)).select(T(0), Y.array() + T(1));
      break;
    case Activation::kMish:
      dd.resize(X.rows(), X.cols());
      MishSecondDerivative(X, c->e, &dd);
      break;
    case Activation::kTanh:
      dd.resize(X.rows(), X.cols());
      dd.array() = T(-2) * Y.array() * (T(1) - Y.array().square());
      break;
  }
  Xbar->array() = d.array() * Ybar.array() + dd.array() * Xdot.array() * Ydotbar.array();
}

// ---------------------------------------------------------------------------------------------------
// LayerNorm

namespace {

template <class T>
struct LayerNormCache : LayerCache {
  Matrix<T> xhat;      // normalized input, D x B
  Vector<T> rstd;      // 1 / sqrt(var + eps) per column
  Matrix<T> xhat_dot;  // tangent of xhat, D x (B K)
  Vector<T> a, v;      // scratch columns
};

// P v = v - mean(v) - xhat mean(xhat .* v): the (symmetric) Jacobian of xhat w.r.t. x, divided by rstd.
template <class T, class V, class X>
auto Project(const V& v, const X& xhat) {
  const Index n = v.size();
  return (v.array() - v.sum() / T(n) - xhat.array() * (xhat.dot(v) / T(n)));
}

}  // namespace

template <class T>
LayerNorm<T>::LayerNorm(Index dim, double eps) : dim_(dim), eps_(eps) {
  if (dim < 1) throw std::invalid_argument("LayerNorm: dimension must be positive");
}

template <class T>
std::vector<ParameterTensor> LayerNorm<T>::parameter_tensors() const {
  return {{"weight", {dim_}, 0}, {"bias", {dim_}, dim_}};
}

template <class T>
void LayerNorm<T>::InitializeParameters(Rng*, T* theta) const {
  VecMap<T>(theta, dim_).setOnes();
  VecMap<T>(theta + dim_, dim_).setZero();
}

template <class T>
std::unique_ptr<LayerCache> LayerNorm<T>::NewCache() const {
  return std::make_unique<LayerNormCache<T>>();
}

template <class T>
void LayerNorm<T>::Forward(const T* theta, const Matrix<T>& X, Matrix<T>* Y, LayerCache* cache,
                           const ForwardContext&) const {
  auto* c = static_cast<LayerNormCache<T>*>(cache);
  const ConstVecMap<T> g(theta, dim_), beta(theta + dim_, dim_);
  const Index batch = X.cols();
  c->xhat.resize(dim_, batch);
  c->rstd.resize(batch);
  Y->resize(dim_, batch);
  for (Index b = 0; b < batch; ++b) {
    const T mean = X.col(b).mean();
    c->xhat.col(b).array() = X.col(b).array() - mean;
    const T r = T(1) / std::sqrt(c->xhat.col(b).squaredNorm() / T(dim_) + T(eps_));
    c->rstd(b) = r;
    c->xhat.col(b) *= r;
    Y->col(b).array() = g.array() * c->xhat.col(b).array() + beta.array();
  }
}

template <class T>
void LayerNorm<T>::Backward(const T* theta, const Matrix<T>&, const Matrix<T>&, const Matrix<T>& dY,
                            LayerCache* cache, Matrix<T>* dX, T* grad) const {
  auto* c = static_cast<LayerNormCache<T>*>(cache);
  const ConstVecMap<T> g(theta, dim_);
  const Index batch = dY.cols();
  if (grad != nullptr) {
    VecMap<T> dg(grad, dim_), db(grad + dim_, dim_);
    for (Index b = 0; b < batch; ++b) {
      dg.array() += dY.col(b).array() * c->xhat.col(b).array();
      db += dY.col(b);
    }
  }
  if (dX == nullptr) return;
  dX->resize(dim_, batch);
  c->a.resize(dim_);
  for (Index b = 0; b < batch; ++b) {
    c->a.array() = g.array() * dY.col(b).array();
    dX->col(b).array() = c->rstd(b) * Project<T>(c->a, c->xhat.col(b));
  }
}

template <class T>
void LayerNorm<T>::Tangent(const T* theta, const Matrix<T>&, const Matrix<T>&, const Matrix<T>& Xdot,
                           LayerCache* cache, Matrix<T>* Ydot) const {
  auto* c = static_cast<LayerNormCache<T>*>(cache);
  const ConstVecMap<T> g(theta, dim_);
  const Index batch = c->xhat.cols();
  const Index k = Xdot.cols() / batch;
  c->xhat_dot.resize(dim_, Xdot.cols());
  Ydot->resize(dim_, Xdot.cols());
  for (Index b = 0; b < batch; ++b) {
    for (Index j = b * k; j < (b + 1) * k; ++j) {
      c->xhat_dot.col(j).array() = c->rstd(b) * Project<T>(Xdot.col(j), c->xhat.col(b));
      Ydot->col(j).array() = g.array() * c->xhat_dot.col(j).array();
    }
  }
}

template <class T>
void LayerNorm<T>::TangentBackward(const T* theta, const Matrix<T>&, const Matrix<T>&, const Matrix<T>& Xdot,
                                   const Matrix<T>&, const Matrix<T>& Ybar, const Matrix<T>& Ydotbar,
                                   LayerCache* cache, Matrix<T>* Xbar, Matrix<T>* Xdotbar, T* grad) const {
  // With r = rstd, xhat_dot = r P xdot and a = g .* ydotbar, q = <a, xhat_dot>:
  //   dS/dxdot = r P a
  //   dS/dx    = r P (g .* ybar + c) - (r q / D) xhat,  c = -(r <a, xhat> / D) (xdot - mean(xdot)) - r m a,
  //              m = mean(xhat .* xdot)
  //   dS/dgain = ybar .* xhat + ydotbar .* xhat_dot,  dS/dbias = ybar.
  auto* c = static_cast<LayerNormCache<T>*>(cache);
  const ConstVecMap<T> g(theta, dim_);
  const Index batch = c->xhat.cols();
  const T dim = T(dim_);
  if (grad != nullptr) {
    VecMap<T> dg(grad, dim_), db(grad + dim_, dim_);
    for (Index b = 0; b < batch; ++b) {
      dg.array() +=
          Ybar.col(b).array() * c->xhat.col(b).array() + Ydotbar.col(b).array() * c->xhat_dot.col(b).array();
      db += Ybar.col(b);
    }
  }
  if (Xbar != nullptr) Xbar->resize(dim_, batch);
  if (Xdotbar != nullptr) Xdotbar->resize(dim_, batch);
  c->a.resize(dim_);
  c->v.resize(dim_);
  for (Index b = 0; b < batch; ++b) {
    const T r = c->rstd(b);
    const auto xhat = c->xhat.col(b);
    c->a.array() = g.array() * Ydotbar.col(b).array();
    if (Xdotbar != nullptr) Xdotbar->col(b).array() = r * Project<T>(c->a, xhat);
    if (Xbar != nullptr) {
      const auto xdot = Xdot.col(b);
      const T q = c->a.dot(c->xhat_dot.col(b));
      const T m = xhat.dot(xdot) / dim;
      const T a_xhat = c->a.dot(xhat);
      const T xdot_mean = xdot.mean();
      c->v.array() = g.array() * Ybar.col(b).array() - (r * a_xhat / dim) * (xdot.array() - xdot_mean) -
                     (r * m) * c->a.array();
      Xbar->col(b).array() = r * Project<T>(c->v, xhat) - (r * q / dim) * xhat.array();
    }
  }
}

// ---------------------------------------------------------------------------------------------------
// Dropout

namespace {

template <class T>
struct DropoutCache : LayerCache {
  Matrix<T> mask;  // 0 or 1 / (1 - p)
  bool active = false;
};

// out = mask .* in (identity when dropout was inactive); `in` has the primal's shape.
template <class T>
void ApplyMask(const DropoutCache<T>& c, const Matrix<T>& in, Matrix<T>* out) {
  if (!c.active) {
    *out = in;
    return;
  }
  out->resize(in.rows(), in.cols());
  out->array() = in.array() * c.mask.array();
}

}  // namespace

template <class T>
Dropout<T>::Dropout(Index dim, double p) : dim_(dim), p_(p) {
  if (dim < 1) throw std::invalid_argument("Dropout: dimension must be positive");
  if (!(p >= 0.0 && p < 1.0))
    throw std::invalid_argument("Dropout: p must be in [0, 1), got " + std::to_string(p));
}

template <class T>
std::unique_ptr<LayerCache> Dropout<T>::NewCache() const {
  return std::make_unique<DropoutCache<T>>();
}

template <class T>
void Dropout<T>::Forward(const T*, const Matrix<T>& X, Matrix<T>* Y, LayerCache* cache,
                         const ForwardContext& ctx) const {
  auto* c = static_cast<DropoutCache<T>*>(cache);
  c->active = ctx.training && p_ > 0.0;
  if (!c->active) {
    *Y = X;
    return;
  }
  if (ctx.rng == nullptr) throw std::invalid_argument("Dropout: training mode needs ForwardContext::rng");
  const T scale = T(1.0 / (1.0 - p_));
  c->mask.resize(X.rows(), X.cols());
  T* m = c->mask.data();
  for (Index i = 0; i < c->mask.size(); ++i) m[i] = ctx.rng->Uniform() < p_ ? T(0) : scale;
  Y->resize(X.rows(), X.cols());
  Y->array() = X.array() * c->mask.array();
}

template <class T>
void Dropout<T>::Backward(const T*, const Matrix<T>&, const Matrix<T>&, const Matrix<T>& dY,
                          LayerCache* cache, Matrix<T>* dX, T*) const {
  if (dX != nullptr) ApplyMask(*static_cast<const DropoutCache<T>*>(cache), dY, dX);
}

template <class T>
void Dropout<T>::Tangent(const T*, const Matrix<T>&, const Matrix<T>&, const Matrix<T>& Xdot,
                         LayerCache* cache, Matrix<T>* Ydot) const {
  const auto* c = static_cast<const DropoutCache<T>*>(cache);
  if (!c->active) {
    *Ydot = Xdot;
    return;
  }
  BroadcastMultiply(c->mask, Xdot, Ydot);
}

template <class T>
void Dropout<T>::TangentBackward(const T*, const Matrix<T>&, const Matrix<T>&, const Matrix<T>&,
                                 const Matrix<T>&, const Matrix<T>& Ybar, const Matrix<T>& Ydotbar,
                                 LayerCache* cache, Matrix<T>* Xbar, Matrix<T>* Xdotbar, T*) const {
  const auto& c = *static_cast<const DropoutCache<T>*>(cache);
  if (Xbar != nullptr) ApplyMask(c, Ybar, Xbar);
  if (Xdotbar != nullptr) ApplyMask(c, Ydotbar, Xdotbar);
}

// ---------------------------------------------------------------------------------------------------
// Identity

template <class T>
void Identity<T>::Forward(const T*, const Matrix<T>& X, Matrix<T>* Y, LayerCache*,
                          const ForwardContext&) const {
  *Y = X;
}

template <class T>
void Identity<T>::Backward(const T*, const Matrix<T>&, const Matrix<T>&, const Matrix<T>& dY, LayerCache*,
                           Matrix<T>* dX, T*) const {
  if (dX != nullptr) *dX = dY;
}

template <class T>
void Identity<T>::Tangent(const T*, const Matrix<T>&, const Matrix<T>&, const Matrix<T>& Xdot, LayerCache*,
                          Matrix<T>* Ydot) const {
  *Ydot = Xdot;
}

template <class T>
void Identity<T>::TangentBackward(const T*, const Matrix<T>&, const Matrix<T>&, const Matrix<T>&,
                                  const Matrix<T>&, const Matrix<T>& Ybar, const Matrix<T>& Ydotbar,
                                  LayerCache*, Matrix<T>* Xbar, Matrix<T>* Xdotbar, T*) const {
  if (Xbar != nullptr) *Xbar = Ybar;
  if (Xdotbar != nullptr) *Xdotbar = Ydotbar;
}

template class Layer<float>;
template class Layer<double>;
template class Linear<float>;
template class Linear<double>;
template class ActivationLayer<float>;
template class ActivationLayer<double>;
template class LayerNorm<float>;
template class LayerNorm<double>;
template class Dropout<float>;
template class Dropout<double>;
template class Identity<float>;
template class Identity<double>;

}  // namespace difftop::nn
