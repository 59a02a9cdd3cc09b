#include "tests/core/nn_testing.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <sstream>

namespace difftop::nn::testing {
namespace {

double Dot(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) { return (a.array() * b.array()).sum(); }

void Print(std::ostream& s, const char* name, const numdiff::Comparison& c) {
  s << name << ": " << c << "\n";
}
void Print(std::ostream& s, const char* name, const std::optional<numdiff::Comparison>& c) {
  if (c) Print(s, name, *c);
}

}  // namespace

Eigen::MatrixXd RandomMatrix(Index rows, Index cols, Rng* rng, double min_abs) {
  Eigen::MatrixXd m(rows, cols);
  for (Index i = 0; i < m.size(); ++i) {
    const double mag = rng->Uniform(min_abs, 1.0);
    m.data()[i] = rng->Bernoulli(0.5) ? mag : -mag;
  }
  return m;
}

std::string FdErrors::ToString() const {
  std::ostringstream s;
  Print(s, "input_gradient", input_gradient);
  Print(s, "parameter_gradient", parameter_gradient);
  Print(s, "tangent", tangent);
  Print(s, "tb_input", tb_input);
  Print(s, "tb_tangent", tb_tangent);
  Print(s, "tb_parameter", tb_parameter);
  if (tb_zero_ybar) s << "tb_zero_ybar: " << *tb_zero_ybar << "\n";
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
  e.input_gradient = numdiff::Compare(dX, numdiff::Gradient(&X, loss));
  if (net->num_parameters() > 0) {
    e.parameter_gradient = numdiff::Compare(grad, numdiff::Gradient(net->mutable_parameters(), loss));
  }

  // Tangent with K columns per primal column: direction k is column c * K + k of every c.
  const Index K = options.k, cols = X.cols();
  const Eigen::MatrixXd Xdot = RandomMatrix(X.rows(), cols * K, &rng);
  forward(X);
  const Eigen::MatrixXd Ydot = net->Tangent(Xdot, &ws);
  Eigen::MatrixXd fd_ydot(Y.rows(), Y.cols() * K);
  for (Index k = 0; k < K; ++k) {
    Eigen::MatrixXd V(X.rows(), cols);
    for (Index c = 0; c < cols; ++c) V.col(c) = Xdot.col(c * K + k);
    const Eigen::MatrixXd d = numdiff::Jvp(forward, X, V);
    for (Index o = 0; o < Y.cols(); ++o) fd_ydot.col(o * K + k) = d.col(o);
  }
  e.tangent = numdiff::Compare(Ydot, fd_ydot);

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
  e.tb_input = numdiff::Compare(Xbar, numdiff::Gradient(&X, s));
  e.tb_tangent = numdiff::Compare(Vbar, numdiff::Gradient(&V, s));
  if (net->num_parameters() > 0) {
    e.tb_parameter = numdiff::Compare(tgrad, numdiff::Gradient(net->mutable_parameters(), s));
  }

  // An empty Ybar means zero.
  forward(X);
  net->Tangent(V, &ws);
  Eigen::MatrixXd xbar0, vbar0, xbar1, vbar1;
  Eigen::VectorXd g0 = Eigen::VectorXd::Zero(net->num_parameters()), g1 = g0;
  net->TangentBackward(Eigen::MatrixXd(), Ydotbar, &ws, &xbar0, &vbar0, &g0);
  net->TangentBackward(Eigen::MatrixXd::Zero(Y.rows(), Y.cols()), Ydotbar, &ws, &xbar1, &vbar1, &g1);
  e.tb_zero_ybar = std::max({numdiff::Compare(xbar0, xbar1).error, numdiff::Compare(vbar0, vbar1).error,
                             net->num_parameters() > 0 ? numdiff::Compare(g0, g1).error : 0.0});
  return e;
}

void ExpectDerivativesMatch(Sequential<double>* net, const Eigen::MatrixXd& X, uint64_t seed, double tol,
                            const FdOptions& options) {
  const FdErrors e = CheckDerivatives(net, X, seed, options);
  SCOPED_TRACE(net->Summary() + e.ToString());
  EXPECT_LT(e.input_gradient.error, tol);
  if (e.parameter_gradient) {
    EXPECT_LT(e.parameter_gradient->error, tol);
  }
  EXPECT_LT(e.tangent.error, tol);
  EXPECT_EQ(e.tb_input.has_value(), net->supports_tangent_backward());
  if (net->supports_tangent_backward()) {
    EXPECT_LT(e.tb_input->error, tol);
    EXPECT_LT(e.tb_tangent->error, tol);
    if (e.tb_parameter) {
      EXPECT_LT(e.tb_parameter->error, tol);
    }
    EXPECT_EQ(*e.tb_zero_ybar, 0.0);
  }
}

}  // namespace difftop::nn::testing
