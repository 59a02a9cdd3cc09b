// Finite-difference checks (core/numdiff.h, double) of the trajectory problem's Jacobian dR/dA and of its
// second-order reverse pass TangentBackward w.r.t. A, theta, z0 and c, for every residual form.
#include "policy/trajectory_problem.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/numdiff.h"

namespace difftop {
namespace {

using Mat = Eigen::MatrixXd;
using Vec = Eigen::VectorXd;

struct Case {
  std::string name;
  LatentModelConfig config;
};

std::vector<Case> Cases() {
  LatentModelConfig base;
  base.latent_dim = 6;
  base.action_dim = 2;
  base.horizon = 4;
  base.cvae_dim = 2;
  base.residual_dim = 5;
  base.dynamics.hidden_dims = {12, 12};
  base.cost.hidden_dims = {12};
  base.gamma = 0.9;
  std::vector<Case> cases;
  cases.push_back({"vector_elu", base});
  LatentModelConfig c = base;
  c.dynamics.activation = nn::Activation::kMish;
  c.cost.activation = nn::Activation::kTanh;
  c.dynamics.layer_norm = true;
  c.smoothness_weight = 0.3;
  c.magnitude_weight = 0.2;
  cases.push_back({"vector_mish_layernorm_linear_terms", c});
  c = base;
  c.residual_dynamics = false;
  c.terminal_cost = false;
  c.cvae_dim = 0;
  cases.push_back({"vector_plain_dynamics_no_terminal_no_cvae", c});
  c = base;
  c.form = CostForm::kScalarChunk;
  c.cost.hidden_dims = {16, 16};
  c.cost.activation = nn::Activation::kELU;
  cases.push_back({"scalar_chunk", c});
  return cases;
}

// A relative error: the largest entry of `want` sets the scale even when it is below 1.
void ExpectClose(const Mat& got, const Mat& want, double rel, const std::string& what) {
  const numdiff::Comparison c = numdiff::Compare(got, want, 1e-12);
  EXPECT_LE(c.error, rel) << what << ": " << c << "\ngot\n" << got << "\nwant\n" << want;
}

class TrajectoryProblem : public ::testing::TestWithParam<Case> {};

TEST_P(TrajectoryProblem, JacobianMatchesFiniteDifferences) {
  const LatentModelConfig& cfg = GetParam().config;
  Rng rng(3);
  LatentModel<double> model(cfg, &rng);
  TrajectoryResidual<double> residual(&model);
  Vec z0 = Vec::Random(cfg.latent_dim), c = Vec::Random(cfg.cvae_dim);
  residual.SetContext(z0, c);
  Vec A = 0.8 * Vec::Random(cfg.num_actions());
  Vec R;
  Mat J;
  ASSERT_TRUE(residual.Evaluate(A, &R, &J));
  EXPECT_EQ(R.size(), cfg.num_residuals());
  const Mat fd = numdiff::Jacobian(
      [&](const Vec& a) {
        Vec r;
        residual.Evaluate(a, &r, nullptr);
        return r;
      },
      A);
  ExpectClose(J, fd, 1e-6, "dR/dA");
  // Causality: with dynamics, residual k does not depend on actions after k.
  if (cfg.form == CostForm::kVector) {
    const int nr = cfg.residual_dim, na = cfg.action_dim;
    for (int k = 0; k + 1 < cfg.horizon; ++k) {
      EXPECT_EQ(J.block(k * nr, (k + 1) * na, nr, cfg.num_actions() - (k + 1) * na).cwiseAbs().maxCoeff(), 0.0);
    }
  }
}

TEST_P(TrajectoryProblem, TangentBackwardMatchesFiniteDifferences) {
  const LatentModelConfig& cfg = GetParam().config;
  Rng rng(5);
  LatentModel<double> model(cfg, &rng);
  TrajectoryResidual<double> residual(&model);
  Vec z0 = Vec::Random(cfg.latent_dim), c = Vec::Random(cfg.cvae_dim);
  Vec A = 0.8 * Vec::Random(cfg.num_actions());
  const int B = 2, nR = cfg.num_residuals();
  const Mat V = Mat::Random(cfg.num_actions(), B), Rbar = Mat::Random(nR, B), Rdotbar = Mat::Random(nR, B);
  Vec theta = model.parameters();
  // S = sum_b <Rbar_b, R> + <Rdotbar_b, J V_b> as a function of everything.
  auto S = [&]() {
    model.set_parameters(theta);
    residual.SetContext(z0, c);
    Vec R;
    Mat J;
    residual.Evaluate(A, &R, &J);
    return (Rbar.transpose() * R).sum() + (Rdotbar.cwiseProduct(J * V)).sum();
  };
  S();
  Mat Abar, z0bar, cbar;
  Vec grad = Vec::Zero(model.num_parameters());
  residual.TangentBackward(A, V, Rbar, Rdotbar, &Abar, &z0bar, &cbar, &grad);
  ExpectClose(Abar.rowwise().sum(), numdiff::Gradient(&A, S), 1e-6, "dS/dA");
  ExpectClose(grad, numdiff::Gradient(&theta, S), 1e-6, "dS/dtheta");
  ExpectClose(z0bar.rowwise().sum(), numdiff::Gradient(&z0, S), 1e-6, "dS/dz0");
  if (cfg.cvae_dim > 0) ExpectClose(cbar.rowwise().sum(), numdiff::Gradient(&c, S), 1e-6, "dS/dc");
  // Columns are independent problems: column 0 alone gives column 0.
  S();  // restore the model and context after the finite differences
  Mat Abar0;
  residual.TangentBackward(A, V.col(0), Rbar.col(0), Rdotbar.col(0), &Abar0, nullptr, nullptr, nullptr);
  ExpectClose(Abar0, Abar.col(0), 1e-12, "column independence");
  // An empty Rbar means zero.
  Mat Abar_e, Abar_z;
  residual.TangentBackward(A, V, Mat(), Rdotbar, &Abar_e, nullptr, nullptr, nullptr);
  residual.TangentBackward(A, V, Mat::Zero(nR, B), Rdotbar, &Abar_z, nullptr, nullptr, nullptr);
  ExpectClose(Abar_e, Abar_z, 1e-14, "empty Rbar");
}

TEST(TrajectoryProblem, ExactHessianColumnsFromTangentBackward) {
  // grad_A [R^T (J e_j)] = (J^T J + sum_i R_i d2R_i/dA2) e_j: check against FD of the gradient J^T R.
  LatentModelConfig cfg = Cases()[0].config;
  Rng rng(9);
  LatentModel<double> model(cfg, &rng);
  TrajectoryResidual<double> residual(&model);
  residual.SetContext(Vec::Random(cfg.latent_dim), Vec::Random(cfg.cvae_dim));
  const Vec A = 0.5 * Vec::Random(cfg.num_actions());
  const int n = cfg.num_actions();
  Vec R;
  Mat J;
  residual.Evaluate(A, &R, &J);
  const Mat E = Mat::Identity(n, n);
  const Mat Rbar = J, Rdotbar = R.replicate(1, n);
  Mat H;
  residual.TangentBackward(A, E, Rbar, Rdotbar, &H, nullptr, nullptr, nullptr);
  // The exact Hessian is the Jacobian of the gradient J^T R.
  const Mat fd = numdiff::Jacobian(
      [&](const Vec& a) {
        Vec r;
        Mat j;
        residual.Evaluate(a, &r, &j);
        return Vec(j.transpose() * r);
      },
      A);
  ExpectClose(H, fd, 1e-6, "exact Hessian");
  ExpectClose(H, H.transpose(), 1e-10, "symmetry");
}

TEST(TrajectoryProblem, CostInitScaleScalesOnlyTheCostsLastLayer) {
  LatentModelConfig c;
  c.latent_dim = 3;
  c.action_dim = 2;
  c.residual_dim = 4;
  c.dynamics.hidden_dims = {5};
  c.cost.hidden_dims = {6};
  Rng rng_a(3), rng_b(3);
  const LatentModel<double> plain(c, &rng_a);
  c.cost_init_scale = 0.1;
  const LatentModel<double> scaled(c, &rng_b);
  EXPECT_EQ(scaled.dynamics().parameters(), plain.dynamics().parameters());
  const nn::Vector<double>& p = plain.cost().parameters();
  const nn::Vector<double>& q = scaled.cost().parameters();
  const nn::Index last = 4 * 6 + 4;  // the last Linear layer: weight (4 x 6) and bias (4)
  EXPECT_EQ(q.head(p.size() - last), p.head(p.size() - last));
  EXPECT_TRUE(q.tail(last).isApprox(0.1 * p.tail(last)));
}

TEST(TrajectoryProblem, NonFiniteInputsAreReported) {
  LatentModelConfig cfg = Cases()[0].config;
  Rng rng(1);
  LatentModel<double> model(cfg, &rng);
  TrajectoryResidual<double> residual(&model);
  Vec z0 = Vec::Zero(cfg.latent_dim);
  z0[0] = std::numeric_limits<double>::quiet_NaN();
  residual.SetContext(z0, Vec::Zero(cfg.cvae_dim));
  Vec R;
  Mat J;
  EXPECT_FALSE(residual.Evaluate(Vec::Zero(cfg.num_actions()), &R, &J));
  EXPECT_THROW(residual.SetContext(Vec::Zero(3), Vec::Zero(cfg.cvae_dim)), std::invalid_argument);
  EXPECT_THROW(residual.Evaluate(Vec::Zero(3), &R, &J), std::invalid_argument);
}

INSTANTIATE_TEST_SUITE_P(Forms, TrajectoryProblem, ::testing::ValuesIn(Cases()),
                         [](const ::testing::TestParamInfo<Case>& p) { return p.param.name; });

}  // namespace
}  // namespace difftop
