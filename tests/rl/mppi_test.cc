// MPPI on known objectives: it finds the optimum of a quadratic reward, mixes in the policy's
// trajectories, and is deterministic for an Rng.
#include "rl/mppi.h"

#include <gtest/gtest.h>

namespace difftop {
namespace {

// z' = z + a, R = -|z + a - goal|^2, V = 0, pi = `policy_action` everywhere.
class QuadraticModel final : public PlanningModel {
 public:
  explicit QuadraticModel(Eigen::Vector2f goal, Eigen::Vector2f policy_action = Eigen::Vector2f::Zero())
      : goal_(goal), policy_action_(policy_action) {}
  int latent_dim() const override { return 2; }
  int action_dim() const override { return 2; }
  void Next(const Eigen::MatrixXf& Z, const Eigen::MatrixXf& A, Eigen::MatrixXf* Z_next,
            Eigen::MatrixXf* R) override {
    *Z_next = Z + A;
    *R = -(Z_next->colwise() - goal_).colwise().squaredNorm();
  }
  void Value(const Eigen::MatrixXf& Z, Rng*, Eigen::MatrixXf* V) override {
    *V = Eigen::MatrixXf::Zero(1, Z.cols());
  }
  void Policy(const Eigen::MatrixXf& Z, double, Rng*, Eigen::MatrixXf* A) override {
    *A = policy_action_.replicate(1, Z.cols());
  }

 private:
  Eigen::Vector2f goal_, policy_action_;
};

MppiConfig Config() {
  MppiConfig c;
  c.iterations = 12;
  c.num_samples = 512;
  c.num_elites = 32;
  c.mixture_coef = 0.0;
  c.temperature = 20.0;
  return c;
}

PlanRequest Request(int horizon) {
  PlanRequest r;
  r.horizon = horizon;
  r.min_std = 0.01;
  r.eval = true;
  return r;
}

// R = -|a - c|^2 whatever the latent, V = 0: every step's optimum is c.
class SeparableModel final : public PlanningModel {
 public:
  explicit SeparableModel(Eigen::Vector2f c) : c_(c) {}
  int latent_dim() const override { return 2; }
  int action_dim() const override { return 2; }
  void Next(const Eigen::MatrixXf& Z, const Eigen::MatrixXf& A, Eigen::MatrixXf* Z_next,
            Eigen::MatrixXf* R) override {
    *Z_next = Z;
    *R = -(A.colwise() - c_).colwise().squaredNorm();
  }
  void Value(const Eigen::MatrixXf& Z, Rng*, Eigen::MatrixXf* V) override {
    *V = Eigen::MatrixXf::Zero(1, Z.cols());
  }
  void Policy(const Eigen::MatrixXf& Z, double, Rng*, Eigen::MatrixXf* A) override {
    *A = Eigen::MatrixXf::Zero(2, Z.cols());
  }

 private:
  Eigen::Vector2f c_;
};

TEST(Mppi, FindsTheOptimumOfAQuadraticReward) {
  // One step: z' = z + a, R = -|z' - goal|^2, optimum a = goal - z0.
  QuadraticModel model(Eigen::Vector2f(0.4f, -0.4f));
  Mppi mppi(Config());
  Rng rng(1);
  const Eigen::VectorXf a = mppi.Plan(&model, Eigen::Vector2f(0.1f, 0.2f), Request(1), &rng);
  EXPECT_NEAR(a(0), 0.3f, 0.03f);
  EXPECT_NEAR(a(1), -0.6f, 0.03f);
  // Five steps of a separable quadratic: every step of the mean goes to the optimum.
  const Eigen::Vector2f c(-0.5f, 0.7f);
  SeparableModel separable(c);
  MppiConfig more = Config();
  more.iterations = 30;  // ten dimensions: more iterations than the two of the single step
  Mppi mppi5(more);
  const Eigen::VectorXf a5 = mppi5.Plan(&separable, Eigen::Vector2f::Zero(), Request(5), &rng);
  EXPECT_LT((a5 - c).norm(), 0.05f);
  ASSERT_EQ(mppi5.mean().cols(), 5);
  for (int t = 0; t < 5; ++t) EXPECT_LT((mppi5.mean().col(t) - c).norm(), 0.1f) << "step " << t;
}

TEST(Mppi, TheOptimumOnTheBoundIsClamped) {
  QuadraticModel model(Eigen::Vector2f(3.0f, 0.0f));  // out of reach: the best action is (1, 0)
  Mppi mppi(Config());
  Rng rng(2);
  const Eigen::VectorXf a = mppi.Plan(&model, Eigen::Vector2f::Zero(), Request(1), &rng);
  EXPECT_NEAR(a(0), 1.0f, 0.02f);
  EXPECT_NEAR(a(1), 0.0f, 0.05f);
}

TEST(Mppi, PolicyTrajectoriesAreMixedIn) {
  // The policy knows the optimum exactly; with one elite and few random samples, it is chosen.
  const Eigen::Vector2f z0(0.0f, 0.0f), goal(0.25f, 0.5f);
  QuadraticModel model(goal, goal);
  MppiConfig c = Config();
  c.iterations = 1;
  c.num_samples = 4;
  c.num_elites = 1;
  c.mixture_coef = 1.0;
  Mppi mppi(c);
  Rng rng(3);
  const Eigen::VectorXf a = mppi.Plan(&model, z0, Request(1), &rng);
  EXPECT_FLOAT_EQ(a(0), 0.25f);
  EXPECT_FLOAT_EQ(a(1), 0.5f);
}

TEST(Mppi, IsDeterministicForAnRng) {
  QuadraticModel model(Eigen::Vector2f(0.2f, 0.3f));
  PlanRequest r = Request(4);
  r.eval = false;
  auto plan = [&](uint64_t seed) {
    Mppi mppi(Config());
    Rng rng(seed);
    return mppi.Plan(&model, Eigen::Vector2f::Zero(), r, &rng);
  };
  EXPECT_EQ(plan(4), plan(4));
  EXPECT_NE(plan(4), plan(5));
}

TEST(Mppi, TheWarmStartCarriesThePlanOver) {
  // One iteration per plan, momentum 0.8 (mean = 0.8 mean + 0.2 fit, the fit ~ the optimum c). From zero
  // every time, the first step's mean is ~0.2 c. Warm-started, a step's mean enters the plan as 0 at the
  // end (horizon 3) and is refitted at each of the 3 plans it takes to reach the front: about
  // (1 - 0.8^3) c = 0.49 c if every fit were c (measured: 0.63 c; the fit is not exactly c).
  const Eigen::Vector2f c(0.6f, -0.3f);
  SeparableModel model(c);
  MppiConfig config = Config();
  config.iterations = 1;
  config.momentum = 0.8;
  auto fraction_of_optimum = [&](bool warm) {
    Mppi mppi(config);
    Rng rng(6);
    PlanRequest r = Request(3);
    double sum = 0.0;
    for (int step = 0; step < 40; ++step) {
      r.first_step = !warm || step == 0;
      mppi.Plan(&model, Eigen::Vector2f::Zero(), r, &rng);
      if (step >= 10) sum += mppi.mean().col(0).dot(c) / c.squaredNorm();
    }
    return sum / 30;
  };
  EXPECT_NEAR(fraction_of_optimum(false), 0.2, 0.05);
  const double warm = fraction_of_optimum(true);
  EXPECT_GT(warm, 0.45);
  EXPECT_LT(warm, 0.8);
}

TEST(Mppi, InvalidConfigsAndRequestsAreErrors) {
  MppiConfig c = Config();
  c.num_elites = 10000;
  EXPECT_THROW(Mppi{c}, std::invalid_argument);
  Mppi mppi(Config());
  QuadraticModel model(Eigen::Vector2f::Zero());
  Rng rng(1);
  EXPECT_THROW(mppi.Plan(&model, Eigen::Vector3f::Zero(), Request(2), &rng), std::invalid_argument);
  EXPECT_THROW(mppi.Plan(&model, Eigen::Vector2f::Zero(), Request(0), &rng), std::invalid_argument);
}

}  // namespace
}  // namespace difftop
