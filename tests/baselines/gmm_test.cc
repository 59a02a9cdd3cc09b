// The Gaussian-mixture head: exact log-likelihoods, the gradient against finite differences
// (core/numdiff.h, double) at random and edge points, a finite loss far from every component, and acting (the most
// likely component's mean, sampling by weight, seeded draws).
#include "baselines/gmm.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "core/numdiff.h"
#include "tests/baselines/baselines_testing.h"

namespace difftop {
namespace {

using Eigen::MatrixXd;
using ::testing::HasSubstr;

MatrixXd Random(Eigen::Index rows, Eigen::Index cols, Rng* rng, double scale = 1.0) {
  MatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = scale * rng->Uniform(-1, 1);
  return m;
}

double Softplus(double x) { return std::log1p(std::exp(x)); }

// d(sum NLL)/d(params) by central differences (core/numdiff.h).
MatrixXd NllGradientFd(const MatrixXd& params, const MatrixXd& actions, int modes, double min_std) {
  MatrixXd p = params;
  return numdiff::Gradient(&p, [&] { return GmmNegLogLikelihood<double>(p, actions, modes, min_std, nullptr); });
}

TEST(Gmm, OneComponentIsAGaussianAndMixturesSumTheirDensities) {
  // One component, one dimension: -log N(a; tanh(m), (softplus(s) + min_std)^2).
  MatrixXd p(3, 1), a(1, 1);
  p << 0.3, -0.2, 5.0;
  a << 0.1;
  const double mu = std::tanh(0.3), sigma = Softplus(-0.2) + 1e-3;
  const double expected = 0.5 * std::pow((0.1 - mu) / sigma, 2) + std::log(sigma) + 0.5 * std::log(2 * M_PI);
  EXPECT_NEAR(GmmNegLogLikelihood<double>(p, a, 1, 1e-3, nullptr), expected, 1e-12);
  // Two components, two dimensions, two columns: the sum over columns of -log sum_k w_k N_k.
  Rng rng(3);
  const MatrixXd params = Random(GmmParamRows(2, 2), 2, &rng), actions = Random(2, 2, &rng);
  double total = 0.0;
  for (int c = 0; c < 2; ++c) {
    const double l0 = params(8, c), l1 = params(9, c);
    double density = 0.0;
    for (int k = 0; k < 2; ++k) {
      double n = (k == 0 ? std::exp(l0) : std::exp(l1)) / (std::exp(l0) + std::exp(l1));
      for (int d = 0; d < 2; ++d) {
        const double m = std::tanh(params(k * 2 + d, c)), s = Softplus(params(4 + k * 2 + d, c)) + 1e-4;
        n *= std::exp(-0.5 * std::pow((actions(d, c) - m) / s, 2)) / (s * std::sqrt(2 * M_PI));
      }
      density += n;
    }
    total -= std::log(density);
  }
  EXPECT_NEAR(GmmNegLogLikelihood<double>(params, actions, 2, 1e-4, nullptr), total, 1e-10);
}

TEST(Gmm, GradientMatchesFiniteDifferences) {
  for (uint64_t seed : {1, 2, 3, 4}) {
    Rng rng(seed);
    const int modes = 1 + static_cast<int>(seed % 4), na = 3;
    const MatrixXd params = Random(GmmParamRows(modes, na), 5, &rng, 1.5), actions = Random(na, 5, &rng, 0.9);
    MatrixXd grad;
    GmmNegLogLikelihood<double>(params, actions, modes, 1e-2, &grad);
    const numdiff::Comparison c = numdiff::Compare(grad, NllGradientFd(params, actions, modes, 1e-2));
    EXPECT_LT(c.error, 1e-7) << "seed " << seed << ": " << c;
  }
}

TEST(Gmm, GradientMatchesFiniteDifferencesAtEdgePoints) {
  const int modes = 3, na = 2;
  Rng rng(9);
  MatrixXd params = Random(GmmParamRows(modes, na), 3, &rng), actions(na, 3);
  // Column 0: the action exactly at component 1's mean (zero residual); column 1: one dominant logit and
  // equal logits elsewhere; column 2: zero parameters (equal weights, tanh and softplus at 0).
  actions.col(0) = params.block(na, 0, na, 1).array().tanh();
  params.block(2 * modes * na, 1, modes, 1) << 8.0, -1.0, -1.0;
  actions.col(1) = Random(na, 1, &rng, 0.5);
  params.col(2).setZero();
  actions.col(2).setZero();
  MatrixXd grad;
  GmmNegLogLikelihood<double>(params, actions, modes, 1e-4, &grad);
  const numdiff::Comparison c = numdiff::Compare(grad, NllGradientFd(params, actions, modes, 1e-4));
  EXPECT_LT(c.error, 1e-7) << c;
  // At the mean of a lone component the mean's gradient is zero.
  MatrixXd one(GmmParamRows(1, 1), 1), a(1, 1);
  one << 0.4, 0.1, 0.0;
  a << std::tanh(0.4);
  GmmNegLogLikelihood<double>(one, a, 1, 1e-4, &grad);
  EXPECT_EQ(grad(0, 0), 0.0);
  EXPECT_EQ(grad(2, 0), 0.0);  // a single logit does not matter
}

TEST(Gmm, StaysFiniteFarFromEveryComponent) {
  const int modes = 2, na = 2;
  MatrixXd params = MatrixXd::Zero(GmmParamRows(modes, na), 1), actions(na, 1);
  params.block(modes * na, 0, modes * na, 1).setConstant(-40.0);  // sigma ~ min_std
  actions << 1.0, -1.0;
  params.block(0, 0, modes * na, 1).setConstant(-3.0);  // both means near -1
  MatrixXd grad;
  const double nll = GmmNegLogLikelihood<double>(params, actions, modes, 1e-4, &grad);
  EXPECT_TRUE(std::isfinite(nll));
  EXPECT_GT(nll, 1e7);
  EXPECT_TRUE(grad.allFinite());
  const Eigen::MatrixXf paramsf = params.cast<float>(), actionsf = actions.cast<float>();
  Eigen::MatrixXf gradf;
  EXPECT_TRUE(std::isfinite(GmmNegLogLikelihood<float>(paramsf, actionsf, modes, 1e-4, &gradf)));
  EXPECT_TRUE(gradf.allFinite());
}

TEST(Gmm, ActsWithTheMostLikelyMeanOrSeededDraws) {
  const int modes = 3, na = 2;
  Eigen::VectorXd p(GmmParamRows(modes, na));
  p << 0.1, 0.2, -0.5, 0.6, 1.0, -1.0,  // means (pre-tanh) of components 0, 1, 2
      0, 0, 0, 0, 0, 0,                 // stds (pre-softplus)
      std::log(0.2), std::log(0.7), std::log(0.1);
  GmmConfig c;
  c.modes = modes;
  EXPECT_EQ(GmmMostLikelyComponent<double>(p, na, modes), 1);
  const Eigen::VectorXd mode = GmmAct<double>(p, na, c, nullptr);
  EXPECT_EQ(mode, Eigen::Vector2d(std::tanh(-0.5), std::tanh(0.6)));
  // sample_mean: a component by weight, its mean.
  c.test_action = GmmTestAction::kSampleMean;
  Rng rng(5);
  int counts[3] = {0, 0, 0};
  for (int i = 0; i < 4000; ++i) {
    const Eigen::VectorXd a = GmmAct<double>(p, na, c, &rng);
    for (int k = 0; k < modes; ++k) {
      if (a == Eigen::Vector2d(std::tanh(p[2 * k]), std::tanh(p[2 * k + 1]))) ++counts[k];
    }
  }
  EXPECT_EQ(counts[0] + counts[1] + counts[2], 4000);
  EXPECT_NEAR(counts[0] / 4000.0, 0.2, 0.02);
  EXPECT_NEAR(counts[1] / 4000.0, 0.7, 0.02);
  EXPECT_NEAR(counts[2] / 4000.0, 0.1, 0.02);
  // sample: a pure function of the Rng's seed, with noise of the component's std.
  c.test_action = GmmTestAction::kSample;
  Rng r1(8), r2(8), r3(9);
  const Eigen::VectorXd s1 = GmmAct<double>(p, na, c, &r1), s2 = GmmAct<double>(p, na, c, &r2);
  EXPECT_EQ(s1, s2);
  EXPECT_NE(s1, GmmAct<double>(p, na, c, &r3));
  EXPECT_THAT(testing::ErrorOf<std::invalid_argument>([&] { GmmAct<double>(p, na, c, nullptr); }),
              HasSubstr("test_action 'sample' needs an Rng"));
}

TEST(Gmm, ShapeErrorsNameTheExpectedRows) {
  const MatrixXd params = MatrixXd::Zero(7, 2), actions = MatrixXd::Zero(2, 2);
  EXPECT_THAT(testing::ErrorOf<std::invalid_argument>(
                  [&] { GmmNegLogLikelihood<double>(params, actions, 2, 1e-4, nullptr); }),
              HasSubstr("expected modes (2 action_dim + 1) = 10 for 2 modes and action_dim 2"));
  const MatrixXd ok = MatrixXd::Zero(10, 3);
  EXPECT_THAT(testing::ErrorOf<std::invalid_argument>(
                  [&] { GmmNegLogLikelihood<double>(ok, actions, 2, 1e-4, nullptr); }),
              HasSubstr("3 parameter columns for 2 actions"));
}

}  // namespace
}  // namespace difftop
