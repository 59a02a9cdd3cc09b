#include "tests/core/nn_testing.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <sstream>

namespace difftop::nn::testing {
namespace {

double Step(double x) {
  return std::cbrt(std::numeric_limits<double>::epsilon()) * std::max(1.0, std::abs(x));
}

// Central difference of the scalar f(x) with respect to every entry of *x (restored afterwards).
template <class Derived>
Eigen::MatrixXd FdGradient(Eigen::MatrixBase<Derived>* x, const std::function<double()>& f) {
  Eigen::MatrixXd g(x->rows(), x->cols());
  for (Index j = 0; j < x->cols(); ++j) {
    for (Index i = 0; i < x->rows(); ++i) {
      const double x0 = (*x)(i, j), h = Step(x0);
      (*x)(i, j) = x0 + h;
      const double fp = f();
      (*x)(i, j) = x0 - h;
      const double fm = f();
      (*x)(i, j) = x0;
      g(i, j) = (fp - fm) / (2 * h);
    }
  }
  return g;
}

double Dot(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) { return (a.array() * b.array()).sum(); }

}  // namespace

Eigen::MatrixXd RandomMatrix(Index rows, Index cols, Rng* rng, double min_abs) {
  Eigen::MatrixXd m(rows, cols);
  for (Index i = 0; i < m.size(); ++i) {
    const double mag = rng->Uniform(min_abs, 1.0);
    m.data()[i] = rng->Bernoulli(0.5) ? mag : -mag;
  }
  return m;
}

double RelativeError(const Eigen::MatrixXd& actual, const Eigen::MatrixXd& expected) {
  if (actual.rows() != expected.rows() || actual.cols() != expected.cols())
    return std::numeric_limits<double>::infinity();
  if (actual.size() == 0) return 0.0;
  const double scale = std::max(1.0, expected.cwiseAbs().maxCoeff());
  return (actual - expected).cwiseAbs().maxCoeff() / scale;
}

std::string FdErrors::ToString() const {
  std::ostringstream s;
  s << "input_gradient " << input_gradient << ", parameter_gradient " << parameter_gradient << ", tangent "
    << tangent << ", tb_input " << tb_input << ", tb_tangent " << tb_tangent << ", tb_parameter "
    << tb_parameter << ", tb_zero_ybar " << tb_zero_ybar;
  return s.str();
}

FdErrors CheckDerivatives(Sequential<double>* net, const Eigen::MatrixXd& X0, uint64_t seed,
                          const FdOptions& options) {
  Rng rng(seed);
  if (options.randomize_parameters) {
    Eigen::VectorXd* p = net->mutable_parameters();
    for (Index i = 0; i < p->size(); ++i) (*p)(i) = rng.Uniform(-1.0, 1.0);
  }
  Sequential<double>::Workspace ws;
  auto forward = [&](const Eigen::MatrixXd& x) -> const Eigen::MatrixXd& {
    Rng dropout(options.dropout_seed);
    return net->Forward(x, &ws, ForwardContext{options.training, &dropout});
  };
  Eigen::MatrixXd X = X0;
  const Eigen::MatrixXd Y = forward(X);
  FdErrors e;

  // First order: L = <R, F(X)>.
  const Eigen::MatrixXd R = RandomMatrix(Y.rows(), Y.cols(), &rng);
  auto loss = [&] { return Dot(R, forward(X)); };
  forward(X);
  Eigen::MatrixXd dX;
  Eigen::VectorXd grad = Eigen::VectorXd::Zero(net->num_parameters());
  net->Backward(R, &ws, &dX, &grad);
  e.input_gradient = RelativeError(dX, FdGradient(&X, loss));
  if (net->num_parameters() > 0) {
    Eigen::VectorXd* p = net->mutable_parameters();
    e.parameter_gradient = RelativeError(grad, FdGradient(p, loss));
  }

  // Tangent with K columns per primal column: direction k is column c * K + k of every c.
  const Index K = options.k, cols = X.cols();
  const Eigen::MatrixXd Xdot = RandomMatrix(X.rows(), cols * K, &rng);
  forward(X);
  const Eigen::MatrixXd Ydot = net->Tangent(Xdot, &ws);
  Eigen::MatrixXd fd_ydot(Y.rows(), Y.cols() * K);
  const double h = Step(X.cwiseAbs().maxCoeff());
  for (Index k = 0; k < K; ++k) {
    Eigen::MatrixXd V(X.rows(), cols);
    for (Index c = 0; c < cols; ++c) V.col(c) = Xdot.col(c * K + k);
    const Eigen::MatrixXd yp = forward(X + h * V);
    const Eigen::MatrixXd ym = forward(X - h * V);
    const Eigen::MatrixXd d = (yp - ym) / (2 * h);
    for (Index o = 0; o < Y.cols(); ++o) fd_ydot.col(o * K + k) = d.col(o);
  }
  e.tangent = RelativeError(Ydot, fd_ydot);

  if (!net->supports_tangent_backward()) return e;

  // Second order: S = <Ybar, F(X)> + <Ydotbar, J(X) V> with one tangent column per sample.
  Eigen::MatrixXd V = RandomMatrix(X.rows(), cols, &rng);
  const Eigen::MatrixXd Ybar = RandomMatrix(Y.rows(), Y.cols(), &rng);
  const Eigen::MatrixXd Ydotbar = RandomMatrix(Y.rows(), Y.cols(), &rng);
  auto s = [&] {
    const double first = Dot(Ybar, forward(X));
    return first + Dot(Ydotbar, net->Tangent(V, &ws));
  };
  forward(X);
  net->Tangent(V, &ws);
  Eigen::MatrixXd Xbar, Vbar;
  Eigen::VectorXd tgrad = Eigen::VectorXd::Zero(net->num_parameters());
  net->TangentBackward(Ybar, Ydotbar, &ws, &Xbar, &Vbar, &tgrad);
  e.tb_input = RelativeError(Xbar, FdGradient(&X, s));
  e.tb_tangent = RelativeError(Vbar, FdGradient(&V, s));
  if (net->num_parameters() > 0) {
    Eigen::VectorXd* p = net->mutable_parameters();
    e.tb_parameter = RelativeError(tgrad, FdGradient(p, s));
  }

  // An empty Ybar means zero.
  forward(X);
  net->Tangent(V, &ws);
  Eigen::MatrixXd xbar0, vbar0, xbar1, vbar1;
  Eigen::VectorXd g0 = Eigen::VectorXd::Zero(net->num_parameters()), g1 = g0;
  net->TangentBackward(Eigen::MatrixXd(), Ydotbar, &ws, &xbar0, &vbar0, &g0);
  net->TangentBackward(Eigen::MatrixXd::Zero(Y.rows(), Y.cols()), Ydotbar, &ws, &xbar1, &vbar1, &g1);
  e.tb_zero_ybar = std::max({RelativeError(xbar0, xbar1), RelativeError(vbar0, vbar1),
                             net->num_parameters() > 0 ? RelativeError(g0, g1) : 0.0});
  return e;
}

void ExpectDerivativesMatch(Sequential<double>* net, const Eigen::MatrixXd& X, uint64_t seed, double tol,
                            const FdOptions& options) {
  const FdErrors e = CheckDerivatives(net, X, seed, options);
  SCOPED_TRACE(net->Summary() + e.ToString());
  EXPECT_GE(e.input_gradient, 0.0);
  EXPECT_LT(e.input_gradient, tol);
  EXPECT_LT(e.parameter_gradient, tol);
  EXPECT_GE(e.tangent, 0.0);
  EXPECT_LT(e.tangent, tol);
  if (net->supports_tangent_backward()) {
    EXPECT_GE(e.tb_input, 0.0);
    EXPECT_LT(e.tb_input, tol);
    EXPECT_GE(e.tb_tangent, 0.0);
    EXPECT_LT(e.tb_tangent, tol);
    EXPECT_LT(e.tb_parameter, tol);
    EXPECT_EQ(e.tb_zero_ybar, 0.0);
  }
}

}  // namespace difftop::nn::testing
