// The finite-difference checker itself: its steps, its derivatives of functions with known derivatives
// (to the accuracy central differences promise), that it restores what it perturbs, and the comparison
// with its worst-entry report and its errors.
#include "core/numdiff.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <sstream>

namespace difftop::numdiff {
namespace {

using ::testing::HasSubstr;

// f(x) = sum_i sin(x_i) x_{i+1} + x_0^3 (cyclic), with its analytic gradient.
double F(const Eigen::VectorXd& x) {
  double s = x[0] * x[0] * x[0];
  for (Index i = 0; i < x.size(); ++i) s += std::sin(x[i]) * x[(i + 1) % x.size()];
  return s;
}
Eigen::VectorXd GradF(const Eigen::VectorXd& x) {
  const Index n = x.size();
  Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
  g[0] = 3 * x[0] * x[0];
  for (Index i = 0; i < n; ++i) {
    g[i] += std::cos(x[i]) * x[(i + 1) % n];
    g[(i + 1) % n] += std::sin(x[i]);
  }
  return g;
}

// r(x) = (x_0 x_1, exp(x_1), x_0 + 2 x_2) and its Jacobian.
Eigen::VectorXd R(const Eigen::VectorXd& x) {
  return Eigen::Vector3d(x[0] * x[1], std::exp(x[1]), x[0] + 2 * x[2]);
}
Eigen::MatrixXd JacR(const Eigen::VectorXd& x) {
  Eigen::MatrixXd J(3, 3);
  J << x[1], x[0], 0, 0, std::exp(x[1]), 0, 1, 0, 2;
  return J;
}

TEST(Numdiff, StepIsCbrtEpsTimesTheLargerOfOneAndTheMagnitude) {
  const double base = std::cbrt(std::numeric_limits<double>::epsilon());
  EXPECT_EQ(RelativeStep(0.0), base);
  EXPECT_EQ(RelativeStep(-0.5), base);
  EXPECT_EQ(RelativeStep(-40.0), 40.0 * base);
  EXPECT_EQ(StepAt(3.0, Options{.step = 1e-3}), 1e-3);
  EXPECT_EQ(DirectionStep(Eigen::Vector2d(0.5, -7.0), {}), 7.0 * base);
  EXPECT_EQ(DirectionStep(Eigen::Vector2d(0.5, -7.0), Options{.step = 1e-2}), 1e-2);
}

TEST(Numdiff, GradientOfASmoothFunctionIsAccurateToEpsToTheTwoThirds) {
  for (double scale : {0.1, 1.0, 30.0}) {
    const Eigen::VectorXd x = scale * Eigen::VectorXd::LinSpaced(6, -1.0, 0.8);
    const Comparison c = Compare(GradientOf(F, x), GradF(x));
    EXPECT_LT(c.error, 1e-8) << "scale " << scale << ": " << c;
  }
}

TEST(Numdiff, InPlaceGradientPerturbsEveryEntryAndRestoresItExactly) {
  Eigen::MatrixXd X(2, 3);
  X << 0.3, -1.2, 2.5, 1e-3, -0.7, 4.0;
  const Eigen::MatrixXd before = X;
  int calls = 0;
  // f(X) = sum_ij (i + 2 j + 1) X_ij^2: gradient 2 (i + 2 j + 1) X_ij, one column after the other.
  auto f = [&] {
    ++calls;
    double s = 0;
    for (Index j = 0; j < X.cols(); ++j) {
      for (Index i = 0; i < X.rows(); ++i) s += (i + 2 * j + 1) * X(i, j) * X(i, j);
    }
    return s;
  };
  const Eigen::MatrixXd g = Gradient(&X, f);
  EXPECT_EQ(calls, 2 * 6);
  EXPECT_EQ(X, before);
  ASSERT_EQ(g.rows(), 2);
  ASSERT_EQ(g.cols(), 3);
  for (Index j = 0; j < 3; ++j) {
    for (Index i = 0; i < 2; ++i) EXPECT_NEAR(g(i, j), 2.0 * (i + 2 * j + 1) * before(i, j), 1e-8);
  }
}

TEST(Numdiff, FixedStepIsUsedAsGiven) {
  // For a cubic the central difference's error is exactly h^2 (the third derivative / 6 times h^2).
  Eigen::VectorXd x(1);
  x << 2.0;
  auto cube = [](const Eigen::VectorXd& y) { return y[0] * y[0] * y[0]; };
  EXPECT_NEAR(GradientOf(cube, x, Options{.step = 0.1})[0], 12.0 + 0.01, 1e-12);
  EXPECT_NEAR(DirectionalDerivative(cube, x, Eigen::VectorXd::Ones(1), Options{.step = 0.1}), 12.01, 1e-12);
}

TEST(Numdiff, JacobianJvpAndDirectionalDerivativeMatchTheirDefinitions) {
  const Eigen::VectorXd x = Eigen::Vector3d(0.4, -1.1, 2.0), v = Eigen::Vector3d(0.3, 0.9, -0.5);
  EXPECT_LT(Compare(Jacobian(R, x), JacR(x)).error, 1e-9);
  auto matrix_r = [](const Eigen::MatrixXd& y) -> Eigen::MatrixXd { return R(y); };
  EXPECT_LT(Compare(Jvp(matrix_r, x, v), JacR(x) * v).error, 1e-9);
  EXPECT_NEAR(DirectionalDerivative(F, x, v), GradF(x).dot(v), 1e-9);
}

TEST(Numdiff, ShapeErrorsAreExplicit) {
  const Eigen::VectorXd x = Eigen::Vector3d(0.4, -1.1, 2.0);
  auto growing = [](const Eigen::VectorXd& y) -> Eigen::VectorXd {
    return Eigen::VectorXd::Constant(y[1] > -1.1 ? 2 : 3, 1.0);
  };
  try {
    Jacobian(growing, x);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("f returned 2 and 3 values for coordinate 1, expected 3 every time"));
  }
  auto identity = [](const Eigen::MatrixXd& y) { return y; };
  try {
    Jvp(identity, x, Eigen::VectorXd::Ones(2));
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("the direction is 2x1, expected the point's shape 3x1"));
  }
}

TEST(Numdiff, CompareReportsTheWorstEntryRelativeToTheLargestExpectedEntry) {
  Eigen::MatrixXd expected(2, 2), actual(2, 2);
  expected << 4.0, -1.0, 0.5, 2.0;
  actual << 4.1, -1.0, 0.5, 1.7;
  const Comparison c = Compare(actual, expected);
  EXPECT_DOUBLE_EQ(c.scale, 4.0);
  EXPECT_DOUBLE_EQ(c.error, 0.3 / 4.0);
  EXPECT_EQ(c.row, 1);
  EXPECT_EQ(c.col, 1);
  EXPECT_EQ(c.actual, 1.7);
  EXPECT_EQ(c.expected, 2.0);
  std::ostringstream s;
  s << c;
  EXPECT_EQ(s.str(), "max |actual - expected| / 4 = 0.075 at (1, 1): actual 1.7, expected 2");
  // Below the floor the error is absolute; a smaller floor makes it relative.
  const Eigen::VectorXd small = Eigen::Vector2d(1e-3, 2e-3), off = Eigen::Vector2d(1e-3, 2.5e-3);
  EXPECT_DOUBLE_EQ(Compare(off, small).error, 5e-4);
  EXPECT_DOUBLE_EQ(Compare(off, small, 1e-12).error, 0.25);
}

TEST(Numdiff, CompareFailsLoudlyOnShapeMismatchAndNonFiniteValues) {
  const Comparison shape = Compare(Eigen::MatrixXd::Zero(2, 3), Eigen::MatrixXd::Zero(3, 2));
  EXPECT_EQ(shape.error, std::numeric_limits<double>::infinity());
  EXPECT_EQ(shape.ToString(), "shape mismatch: actual vs expected 2x3 vs 3x2");
  Eigen::Vector3d nan_at_2(0.0, 1.0, std::numeric_limits<double>::quiet_NaN());
  const Comparison nan = Compare(nan_at_2, Eigen::Vector3d(0.0, 1.0, 2.0));
  EXPECT_EQ(nan.error, std::numeric_limits<double>::infinity());
  EXPECT_EQ(nan.row, 2);
  EXPECT_EQ(Compare(Eigen::MatrixXd(0, 4), Eigen::MatrixXd(0, 4)).error, 0.0);
}

}  // namespace
}  // namespace difftop::numdiff
