#pragma once
/// Finite differences in double precision: the numerical twin of every analytic derivative in difftop
/// (as Crocoddyl pairs each model with its NumDiff version). Every gradient test compares a backward,
/// tangent, Jacobian or loss gradient against these functions; they have no test-framework dependency,
/// so they also serve to check a new layer, encoder or residual by hand.
///
/// Central differences. The derivative along coordinate i is
///   (f(x + h_i e_i) - f(x - h_i e_i)) / (2 h_i),  h_i = cbrt(eps) * max(1, |x_i|),  eps = 2.2e-16,
/// the step that balances the O(h^2) truncation error against the O(eps / h) rounding error (h ~ 6e-6
/// for |x_i| <= 1; the derivative is then good to ~eps^(2/3) ~ 4e-11 of the function's scale). A
/// directional derivative along v uses one step for the whole direction, cbrt(eps) * max(1, max_i |x_i|)
/// (v with entries of order 1). Options::step fixes the step instead: for functions evaluated in float
/// (~1e-3 .. 1e-2) or for solves whose own tolerance limits the resolution.
///
///   Eigen::MatrixXd X = ...;                                 // a variable that f reads
///   auto f = [&] { return (R.array() * net.Forward(X, &ws).array()).sum(); };
///   const Eigen::MatrixXd fd = numdiff::Gradient(&X, f);     // X is restored bit for bit
///   const numdiff::Comparison c = numdiff::Compare(dX, fd);  // dX: the analytic gradient
///   EXPECT_LT(c.error, 1e-7) << c;  // "max |actual - expected| / 1.3 = 2e-09 at (2, 0): actual ..."
///
/// Two forms: the in-place one (Gradient(&x, f)) perturbs a variable that f() reads, which suits
/// parameters held inside a network or inputs captured by a lambda; the functional ones (GradientOf,
/// Jacobian, Jvp, DirectionalDerivative) evaluate f at perturbed copies of x. Both evaluate f at exactly
/// x + h and x - h (x +- h v for directions), in that order, per coordinate.
///
/// Comparison: Compare(actual, expected) reports max |actual - expected| relative to
/// max(scale_floor, max |expected|) (the largest entry; scale_floor 1 makes tiny gradients compare
/// absolutely), with the worst entry's index and values for the failure message. A shape mismatch or a
/// non-finite difference gives error = infinity.
///
/// Cost: 2 n evaluations of f for n coordinates (2 per direction). Not thread-safe for the in-place
/// form (it writes *x); the functional forms are as thread-safe as f.

#include <Eigen/Core>
#include <functional>
#include <iosfwd>
#include <string>

namespace difftop::numdiff {

using Index = Eigen::Index;

struct Options {
  /// 0: the relative step cbrt(eps) * max(1, |x|) (see the file comment); > 0: this step everywhere.
  double step = 0.0;
};

/// cbrt(eps) * max(1, |x|).
double RelativeStep(double x);
/// options.step if set, else RelativeStep(x).
double StepAt(double x, const Options& options);

/// d f / d x by central differences, perturbing each entry of *x in turn (column by column, and
/// restoring it exactly); f() must read *x. Returns a matrix of x's shape.
template <class Derived>
Eigen::MatrixXd Gradient(Eigen::MatrixBase<Derived>* x, const std::function<double()>& f,
                         const Options& options = {}) {
  Eigen::MatrixXd g(x->rows(), x->cols());
  for (Index j = 0; j < x->cols(); ++j) {
    for (Index i = 0; i < x->rows(); ++i) {
      const double x0 = (*x)(i, j), h = StepAt(x0, options);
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

/// The gradient of f at x (x itself is not modified).
Eigen::VectorXd GradientOf(const std::function<double(const Eigen::VectorXd&)>& f, const Eigen::VectorXd& x,
                           const Options& options = {});

/// The Jacobian (m x n) of f: R^n -> R^m at x; column j = (f(x + h_j e_j) - f(x - h_j e_j)) / (2 h_j).
/// Every evaluation must return m values (std::invalid_argument otherwise).
Eigen::MatrixXd Jacobian(const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f,
                         const Eigen::VectorXd& x, const Options& options = {});

/// The step of a directional derivative at x: options.step if set, else cbrt(eps) * max(1, max |x|).
double DirectionStep(const Eigen::Ref<const Eigen::MatrixXd>& x, const Options& options);

/// Jacobian-vector product of a matrix function: (f(x + h v) - f(x - h v)) / (2 h), h = DirectionStep.
/// v has x's shape (std::invalid_argument otherwise).
Eigen::MatrixXd Jvp(const std::function<Eigen::MatrixXd(const Eigen::MatrixXd&)>& f, const Eigen::MatrixXd& x,
                    const Eigen::MatrixXd& v, const Options& options = {});

/// Directional derivative of a scalar function: (f(x + h v) - f(x - h v)) / (2 h), h = DirectionStep.
double DirectionalDerivative(const std::function<double(const Eigen::VectorXd&)>& f, const Eigen::VectorXd& x,
                             const Eigen::VectorXd& v, const Options& options = {});

/// An analytic derivative against its finite-difference twin (see the file comment).
struct Comparison {
  /// max |actual - expected| / scale; 0 for empty matrices, infinity for a shape mismatch or a
  /// non-finite difference.
  double error = 0.0;
  /// max(scale_floor, max |expected|).
  double scale = 1.0;
  /// The worst entry (-1, -1 when empty or mismatched) and its two values.
  Index row = -1, col = -1;
  double actual = 0.0, expected = 0.0;
  /// "AxB vs CxD" when the shapes differ, else empty.
  std::string shape_mismatch;

  /// E.g. "max |actual - expected| / 1.3 = 2.1e-09 at (2, 0): actual 0.418, expected 0.418".
  std::string ToString() const;
};

Comparison Compare(const Eigen::Ref<const Eigen::MatrixXd>& actual,
                   const Eigen::Ref<const Eigen::MatrixXd>& expected, double scale_floor = 1.0);

/// Writes ToString() (so that gtest's `<< comparison` prints it).
std::ostream& operator<<(std::ostream& out, const Comparison& c);

}  // namespace difftop::numdiff
