// DiffTOP-RL: the return as square-root residuals (its Jacobian and second-order pass against finite
// differences), LM planning finds the known optimum of a toy return (and agrees with MPPI there), the
// solve's implicit gradient and the full policy-gradient loss (through the solver and the encoder) match
// finite differences, and the agent is deterministic and resumes exactly in the online loop.
#include "rl/difftop_rl.h"

#include <gtest/gtest.h>

#include <map>
#include <memory>
#include <string>
#include <tuple>

#include "core/errors.h"
#include "core/json_io.h"
#include "core/numdiff.h"
#include "core/parallel.h"
#include "core/paths.h"
#include "rl/mppi.h"
#include "rl/replay_buffer.h"
#include "rl/rl_config.h"
#include "rl/tdmpc_agent.h"
#include "tests/rl/rl_testing.h"

namespace difftop {
namespace {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;

// ---------------------------------------------------------------------------------------------------------
// A toy return with a known optimum: latent z (1), actions (2); z' = z + 0.1; R = sum_i bump(a_i - 0.3 z)
// with bump(x) = tanh(4 (x - t1_i)) - tanh(4 (x - t2_i)), whose maximum is at the midpoint (symmetric and
// unimodal); Q = 0, pi = 0. The optimum of step k is a_i = (t1_i + t2_i) / 2 + 0.3 z_k.
struct ToyReturn {
  nn::Sequential<double> dynamics, reward, q1, q2, pi;
  Eigen::Vector2d t1{-0.5, 0.1}, t2{0.1, 0.9};
  static constexpr double kSlope = 4.0, kShift = 0.3, kStep = 0.1;

  ToyReturn() {
    dynamics.Add(std::make_unique<nn::Linear<double>>(3, 1));
    (*dynamics.mutable_parameters()) << 1, 0, 0, kStep;  // weight (1 x 3), bias
    reward.Add(std::make_unique<nn::Linear<double>>(3, 4));
    reward.Add(std::make_unique<nn::ActivationLayer<double>>(nn::Activation::kTanh, 4));
    reward.Add(std::make_unique<nn::Linear<double>>(4, 1));
    Mat W = Mat::Zero(4, 3);
    Vec b(4);
    for (int i = 0; i < 2; ++i) {
      W(2 * i, 0) = W(2 * i + 1, 0) = -kSlope * kShift;
      W(2 * i, 1 + i) = W(2 * i + 1, 1 + i) = kSlope;
      b(2 * i) = -kSlope * t1(i);
      b(2 * i + 1) = -kSlope * t2(i);
    }
    SetLinear(&reward, 0, W, b);
    SetLinear(&reward, 2, (Mat(1, 4) << 1, -1, 1, -1).finished(), Vec::Zero(1));
    for (nn::Sequential<double>* q : {&q1, &q2}) q->Add(std::make_unique<nn::Linear<double>>(3, 1));
    pi.Add(std::make_unique<nn::Linear<double>>(1, 2));
    pi.Add(std::make_unique<nn::ActivationLayer<double>>(nn::Activation::kTanh, 2));
  }
  static void SetLinear(nn::Sequential<double>* net, int layer, const Mat& W, const Vec& b) {
    // Linear stores its weight column-major (out x in), then the bias.
    Vec* p = net->mutable_parameters();
    const nn::Index o = net->parameter_offset(layer);
    p->segment(o, W.size()) = Eigen::Map<const Vec>(W.data(), W.size());
    p->segment(o + W.size(), b.size()) = b;
  }
  ReturnNetworks<double> networks() const { return {&dynamics, &reward, &q1, &q2, &pi, 1, 2}; }
  double MaxReward() const {
    double m = 0.0;
    for (int i = 0; i < 2; ++i) m += 2.0 * std::tanh(kSlope * (t2(i) - t1(i)) / 2.0);
    return m;
  }
  Eigen::Vector2d Optimum(double z) const { return (t1 + t2) / 2.0 + Eigen::Vector2d::Constant(kShift * z); }
};

// The toy return as MPPI's PlanningModel (float).
class ToyPlanningModel final : public PlanningModel {
 public:
  explicit ToyPlanningModel(const ToyReturn& toy) : toy_(toy) {}
  int latent_dim() const override { return 1; }
  int action_dim() const override { return 2; }
  void Next(const Eigen::MatrixXf& Z, const Eigen::MatrixXf& A, Eigen::MatrixXf* Z_next,
            Eigen::MatrixXf* R) override {
    Mat X(3, Z.cols());
    X << Z.cast<double>(), A.cast<double>();
    *Z_next = toy_.dynamics.Forward(X, &ws_).cast<float>();
    *R = toy_.reward.Forward(X, &ws_).cast<float>();
  }
  void Value(const Eigen::MatrixXf& Z, Rng*, Eigen::MatrixXf* V) override {
    *V = Eigen::MatrixXf::Zero(1, Z.cols());
  }
  void Policy(const Eigen::MatrixXf& Z, double, Rng*, Eigen::MatrixXf* A) override {
    *A = Eigen::MatrixXf::Zero(2, Z.cols());
  }

 private:
  const ToyReturn& toy_;
  nn::Sequential<double>::Workspace ws_;
};

TEST(ReturnResidual, HalfTheSquaredResidualsIsTheNegatedReturnPlusAConstant) {
  ToyReturn toy;
  ReturnResidualConfig rc;
  ReturnResidual<double> residual(toy.networks(), 3, 0.9, rc);
  residual.SetContext(Vec::Constant(1, 0.2), Vec());
  residual.SetOffsets(5.0, 7.0);
  const double constant = 5.0 * (1 + 0.9 + 0.81) + 7.0 * 0.729;
  Rng rng(1);
  for (int trial = 0; trial < 5; ++trial) {
    Vec A(6);
    for (int i = 0; i < 6; ++i) A(i) = rng.Uniform(-1, 1);
    Vec R;
    ASSERT_TRUE(residual.Evaluate(A, &R, nullptr));
    EXPECT_NEAR(0.5 * R.squaredNorm(), constant - residual.Return(A), 1e-12);
  }
  // At the offset there is no real residual.
  residual.SetOffsets(0.0, 7.0);
  Vec R;
  EXPECT_FALSE(residual.Evaluate(toy.Optimum(0.2).replicate(3, 1), &R, nullptr));
}

TEST(LmPlanner, FindsTheOptimumOfAKnownReturnAndAgreesWithMppi) {
  ToyReturn toy;
  DifftopRlConfig config;
  config.solver.max_iterations = 60;
  config.residual.reward_offset = toy.MaxReward();  // the supremum: the best Gauss-Newton model
  config.residual.offset_margin = 1e-3;
  const int H = 3;
  ReturnSolvers<double> solvers(config, toy.networks());
  ReturnSolvers<double>::Entry& e = solvers.At(H, 0.9);
  const double z0 = 0.5;
  Vec A_star;
  const SolveSummary s = e.optimizer->Solve(Vec::Constant(1, z0), Vec(), Vec::Zero(2 * H), &A_star);
  ASSERT_FALSE(s.numerical_failure) << s.failure;
  for (int k = 0; k < H; ++k) {
    const Eigen::Vector2d opt = toy.Optimum(z0 + ToyReturn::kStep * k);
    EXPECT_LT((A_star.segment(2 * k, 2) - opt).norm(), 1e-4) << "step " << k << ": " << A_star.transpose();
  }
  // The linear form gamma^(k/2) (c - R_k) has the same optimum here only because the steps are
  // independent; the square-root form's optimum is the return's for any model. MPPI on the same return:
  ToyPlanningModel model(toy);
  MppiConfig mc;
  mc.iterations = 20;
  mc.num_samples = 512;
  mc.num_elites = 32;
  mc.mixture_coef = 0.0;
  mc.temperature = 200.0;
  Mppi mppi(mc);
  PlanRequest request;
  request.horizon = H;
  request.discount = 0.9;
  request.min_std = 0.01;
  request.eval = true;
  Rng rng(3);
  const Eigen::VectorXf a_mppi = mppi.Plan(&model, Eigen::VectorXf::Constant(1, z0), request, &rng);
  // MPPI's mean (its executed action is one elite, drawn by weight, on a return that is flat near the top).
  EXPECT_LT((mppi.mean().col(0).cast<double>() - A_star.head(2)).norm(), 0.05)
      << mppi.mean().col(0).transpose();
  EXPECT_LT((a_mppi.cast<double>() - A_star.head(2)).norm(), 0.2) << a_mppi.transpose();
  // The float planner (as the agent uses it) on the same networks.
  nn::Sequential<float> d, r, q1, q2, p;
  auto to_float = [](const nn::Sequential<double>& net, nn::Sequential<float>* out) {
    for (nn::Index i = 0; i < net.num_layers(); ++i) {
      if (net.layer(i).type_name() == "Linear") {
        out->Add(std::make_unique<nn::Linear<float>>(net.layer(i).in_rows(), net.layer(i).out_rows()));
      } else {
        out->Add(
            std::make_unique<nn::ActivationLayer<float>>(nn::Activation::kTanh, net.layer(i).out_rows()));
      }
    }
    out->set_parameters(net.parameters().cast<float>());
  };
  to_float(toy.dynamics, &d);
  to_float(toy.reward, &r);
  to_float(toy.q1, &q1);
  to_float(toy.q2, &q2);
  to_float(toy.pi, &p);
  LmPlanner lm(config, {&d, &r, &q1, &q2, &p, 1, 2});
  const Eigen::VectorXf a_lm = lm.Plan(&model, Eigen::VectorXf::Constant(1, z0), request, &rng);
  EXPECT_FALSE(lm.last_summary().numerical_failure);
  EXPECT_LT((a_lm.cast<double>() - toy.Optimum(z0)).norm(), 1e-3) << a_lm.transpose();
  EXPECT_EQ(lm.last_init(), Eigen::VectorXf::Zero(2 * H));  // pi's rollout: pi = 0
}

TEST(LmPlanner, AnOptimumBeyondTheBoxIsOnTheBound) {
  ToyReturn far;
  far.t1 << 1.2, -1.9;  // bump centres 1.5 and -1.5 (+ 0.3 z, z = 0): out of [-1, 1]
  far.t2 << 1.8, -1.1;
  // Rebuild the reward layer with the new centres.
  Mat W = Mat::Zero(4, 3);
  Vec b(4);
  for (int i = 0; i < 2; ++i) {
    W(2 * i, 0) = W(2 * i + 1, 0) = -ToyReturn::kSlope * ToyReturn::kShift;
    W(2 * i, 1 + i) = W(2 * i + 1, 1 + i) = ToyReturn::kSlope;
    b(2 * i) = -ToyReturn::kSlope * far.t1(i);
    b(2 * i + 1) = -ToyReturn::kSlope * far.t2(i);
  }
  ToyReturn::SetLinear(&far.reward, 0, W, b);
  DifftopRlConfig config;
  config.solver.max_iterations = 40;
  config.residual.reward_offset = far.MaxReward();
  ReturnSolvers<double> solvers(config, far.networks());
  Vec A_star;
  const SolveSummary s = solvers.At(1, 0.9).optimizer->Solve(Vec::Zero(1), Vec(), Vec::Zero(2), &A_star);
  ASSERT_FALSE(s.numerical_failure) << s.failure;
  EXPECT_DOUBLE_EQ(A_star(0), 1.0);
  EXPECT_DOUBLE_EQ(A_star(1), -1.0);
  EXPECT_EQ(s.active_bounds, 2);
}

// ---------------------------------------------------------------------------------------------------------
// A TD-MPC model in double with every parameter random (its zero-initialized last layers would hide
// gradients).
TdmpcConfig TinyModelConfig(int horizon) {
  TdmpcConfig c;
  c.encoder.latent_dim = 3;
  c.encoder.state.hidden_dims = {5};
  c.encoder.state.activation = nn::Activation::kELU;
  c.mlp_dim = 6;
  c.horizon = horizon;
  c.discount = 0.9;
  return c;
}

TdmpcModel<double> RandomModel(int action_dim, int horizon, uint64_t seed, double scale = 0.4) {
  Rng rng(seed);
  TdmpcModel<double> model(TinyModelConfig(horizon), "state", testing::PointEnv().dims(), action_dim, &rng);
  auto randomize = [&](Vec v) {
    for (Eigen::Index i = 0; i < v.size(); ++i) v(i) = rng.Normal(0.0, scale);
    return v;
  };
  Vec theta = randomize(model.model_parameters());
  // Q2 above Q1 everywhere (its last bias, the last parameter): min(Q1, Q2) = Q1 away from any tie, where
  // finite differences would straddle the kink.
  theta(theta.size() - 1) += 20.0;
  model.set_model_parameters(theta);
  model.set_pi_parameters(randomize(model.pi_parameters()));
  return model;
}

// The problem's parameters [dynamics, reward, q1, q2, pi] as one vector, and setting them.
Vec ProblemParameters(const TdmpcModel<double>& m) {
  const Vec theta = m.model_parameters();
  const nn::Index enc = m.encoder_num_parameters();
  Vec p(theta.size() - enc + m.pi_parameters().size());
  p << theta.tail(theta.size() - enc), m.pi_parameters();
  return p;
}
void SetProblemParameters(const Vec& p, TdmpcModel<double>* m) {
  Vec theta = m->model_parameters();
  const nn::Index enc = m->encoder_num_parameters(), heads = theta.size() - enc;
  theta.tail(heads) = p.head(heads);
  m->set_model_parameters(theta);
  m->set_pi_parameters(p.tail(p.size() - heads));
}

Vec RandomVector(int n, Rng* rng, double lo = -1.0, double hi = 1.0) {
  Vec v(n);
  for (int i = 0; i < n; ++i) v(i) = rng->Uniform(lo, hi);
  return v;
}

TEST(ReturnResidual, JacobianMatchesFiniteDifferences) {
  TdmpcModel<double> model = RandomModel(2, 3, 11);
  ReturnResidual<double> residual(ReturnNetworksOf(model), 3, 0.9, ReturnResidualConfig{});
  Rng rng(2);
  residual.SetContext(RandomVector(model.latent_dim(), &rng), Vec());
  residual.SetOffsets(10.0, 20.0);
  const Vec A = RandomVector(6, &rng, -0.8, 0.8);
  Vec R;
  Mat J;
  ASSERT_TRUE(residual.Evaluate(A, &R, &J));
  const Mat fd = numdiff::Jacobian(
      [&](const Vec& a) {
        Vec r;
        EXPECT_TRUE(residual.Evaluate(a, &r, nullptr));
        return r;
      },
      A);
  const numdiff::Comparison c = numdiff::Compare(J, fd);
  EXPECT_LT(c.error, 1e-7) << c;
  // Causality: step k's reward does not depend on later actions.
  for (int k = 0; k < 3; ++k) EXPECT_EQ(J.block(k, 2 * (k + 1), 1, 6 - 2 * (k + 1)).norm(), 0.0);
  // JacobianAtLastPoint after a forward-only Evaluate gives the same J.
  ASSERT_TRUE(residual.Evaluate(A, &R, nullptr));
  Mat J2;
  ASSERT_TRUE(residual.JacobianAtLastPoint(&J2));
  EXPECT_EQ(J, J2);
}

TEST(ReturnResidual, TangentBackwardMatchesFiniteDifferences) {
  // S = <Rbar, R(A)> + <Rdotbar, J(A) V>: its gradient in A, z0 and every parameter.
  TdmpcModel<double> model = RandomModel(2, 2, 12);
  ReturnResidual<double> residual(ReturnNetworksOf(model), 2, 0.9, ReturnResidualConfig{});
  Rng rng(3);
  Vec z0 = RandomVector(model.latent_dim(), &rng);
  Vec A = RandomVector(4, &rng, -0.8, 0.8);
  const Vec V = RandomVector(4, &rng), Rbar = RandomVector(3, &rng), Rdotbar = RandomVector(3, &rng);
  auto S = [&] {
    residual.SetContext(z0, Vec());
    residual.SetOffsets(10.0, 20.0);
    Vec R;
    Mat J;
    EXPECT_TRUE(residual.Evaluate(A, &R, &J));
    return Rbar.dot(R) + Rdotbar.dot(J * V);
  };
  S();
  Mat Abar, z0bar, cbar;
  Vec grad = Vec::Zero(residual.num_parameters());
  residual.TangentBackward(A, V, Rbar, Rdotbar, &Abar, &z0bar, &cbar, &grad);
  EXPECT_LT(numdiff::Compare(Abar, numdiff::Gradient(&A, S)).error, 1e-6);
  EXPECT_LT(numdiff::Compare(z0bar, numdiff::Gradient(&z0, S)).error, 1e-6);
  Vec theta = ProblemParameters(model);
  const Vec fd = numdiff::Gradient(&theta, [&] {
    SetProblemParameters(theta, &model);
    return S();
  });
  SetProblemParameters(theta, &model);
  const numdiff::Comparison c = numdiff::Compare(grad, fd);
  EXPECT_LT(c.error, 1e-6) << c;
  EXPECT_GT(grad.norm(), 1e-3);
}

// The solve's first action, converged tightly (one action per step: the Gauss-Newton model has full rank).
DifftopRlConfig TightSolve(BackwardMode mode) {
  DifftopRlConfig c;
  c.solver.max_iterations = 200;
  c.solver.damping = 1.0;
  c.backward.mode = mode;
  c.backward.implicit_damping = 0.0;
  c.residual.reward_offset = 6.0;  // above the random rewards: the offsets stay these constants
  c.residual.value_offset = 8.0;
  c.residual.offset_margin = 1e-3;
  return c;
}

// Newton steps with the exact Hessian on the free coordinates: LM stops where the cost (which includes
// the offsets) no longer resolves the decrease, ~1e-8 of the gradient; the finite differences of the
// implicit modes need the optimum itself (as tests/policy/trajectory_optimizer_test.cc polishes).
void Polish(ReturnResidual<double>* r, Vec* a) {
  const int n = static_cast<int>(a->size());
  for (int it = 0; it < 4; ++it) {
    Vec R;
    Mat J, H;
    r->Evaluate(*a, &R, &J);
    const Vec g = J.transpose() * R;
    r->TangentBackward(*a, Mat::Identity(n, n), J, R.replicate(1, n), &H, nullptr, nullptr, nullptr);
    std::vector<int> free;
    for (int i = 0; i < n; ++i) {
      if (!(((*a)[i] <= -1.0 && g[i] > 0) || ((*a)[i] >= 1.0 && g[i] < 0))) free.push_back(i);
    }
    Mat Hf(free.size(), free.size());
    Vec gf(free.size());
    for (std::size_t i = 0; i < free.size(); ++i) {
      gf[i] = g[free[i]];
      for (std::size_t j = 0; j < free.size(); ++j) Hf(i, j) = H(free[i], free[j]);
    }
    const Vec step = Hf.ldlt().solve(gf);
    for (std::size_t i = 0; i < free.size(); ++i) (*a)[free[i]] -= step[i];
  }
}

// The polished solution from pi's rollout.
Vec SolvePolished(ReturnSolvers<double>::Entry* e, const Vec& z0) {
  e->residual->SetContext(z0, Vec());
  Vec A;
  const SolveSummary s = e->optimizer->Solve(z0, Vec(), e->residual->PolicyRollout(), &A);
  EXPECT_FALSE(s.numerical_failure) << s.failure;
  Polish(e->residual.get(), &A);
  return A;
}

TEST(PolicyGradientLoss, TheSolvesImplicitGradientMatchesFiniteDifferences) {
  // The first of the random models (seeds 21, 22, ...) whose optimal first action is interior.
  uint64_t seed = 21;
  for (;; ++seed) {
    ASSERT_LT(seed, 60u) << "no random model with an interior first action";
    TdmpcModel<double> m = RandomModel(1, 3, seed, 0.5);
    ReturnSolvers<double> s(TightSolve(BackwardMode::kImplicitExact), ReturnNetworksOf(m));
    Rng r(4);
    const Vec z = RandomVector(m.latent_dim(), &r);
    ReturnSolvers<double>::Entry& e = s.At(3, 0.9);
    e.residual->SetContext(z, Vec());
    Vec A;
    e.optimizer->Solve(z, Vec(), e.residual->PolicyRollout(), &A);
    if (std::abs(A(0)) < 0.9) break;
  }
  TdmpcModel<double> model = RandomModel(1, 3, seed, 0.5);
  const DifftopRlConfig config = TightSolve(BackwardMode::kImplicitExact);
  ReturnSolvers<double> solvers(config, ReturnNetworksOf(model));
  ReturnSolvers<double>::Entry& e = solvers.At(3, 0.9);
  Rng rng(4);
  Vec z0 = RandomVector(model.latent_dim(), &rng);
  auto first_action = [&] { return SolvePolished(&e, z0)(0); };
  const double a0 = first_action();
  ASSERT_GT(std::abs(a0), 0.0);
  ASSERT_LT(std::abs(a0), 1.0) << "the test needs an interior first action";
  Vec dL_dA = Vec::Zero(3);
  dL_dA(0) = 1.0;
  Vec grad = Vec::Zero(e.residual->num_parameters()), dz0;
  const BackwardSummary b = e.optimizer->Backward(dL_dA, &grad, &dz0, nullptr);
  ASSERT_TRUE(b.ok) << b.failure;
  numdiff::Options fd_options;
  fd_options.step = 1e-5;
  const numdiff::Comparison cz = numdiff::Compare(dz0, numdiff::Gradient(&z0, first_action, fd_options));
  EXPECT_LT(cz.error, 1e-4) << cz;
  Vec theta = ProblemParameters(model);
  const Vec fd = numdiff::Gradient(
      &theta,
      [&] {
        SetProblemParameters(theta, &model);
        return first_action();
      },
      fd_options);
  SetProblemParameters(theta, &model);
  const numdiff::Comparison c = numdiff::Compare(grad, fd);
  EXPECT_LT(c.error, 1e-4) << c;
  EXPECT_GT(grad.norm(), 1e-3);
}

TEST(PolicyGradientLoss, TheFullGradientThroughSolverAndEncoderMatchesFiniteDifferences) {
  // L = L_pg of the model loss's z_0 = h(o_0), the model loss's own terms switched off: its gradient in
  // the encoder (through z_0), the problem's parameters and pi, against finite differences of the loss with
  // the outer critic held fixed (a frozen copy scoring a*_0 at the unperturbed latents).
  const DifftopRlConfig config = TightSolve(BackwardMode::kImplicitExact);
  SequenceBatch batch_f;
  {
    testing::PointEnv env(8);
    ReplayBuffer buffer(env.dims(), 2, 100);
    Rng rng(5);
    for (int e = 0; e < 2; ++e) {
      RlEpisode ep;
      ep.obs.Resize(env.dims(), 9, 1);
      SetObsFrame(env.Reset(e), env.dims(), 0, 0, &ep.obs);
      ep.actions.resize(2, 8);
      ep.rewards.resize(8);
      for (int t = 0; t < 8; ++t) {
        ep.actions.col(t) = Eigen::Vector2f(rng.Uniform(-1, 1), rng.Uniform(-1, 1));
        RlStep s = env.Step(ep.actions.col(t));
        ep.rewards(t) = static_cast<float>(s.reward);
        SetObsFrame(s.observation, env.dims(), t + 1, 0, &ep.obs);
      }
      buffer.Add(std::move(ep));
    }
    buffer.Sample(3, 1, &rng, &batch_f);
  }
  const SequenceBatchT<double> batch = testing::ToDouble(batch_f);
  // The first random model (seeds 31, 32, ...) whose solutions move an interior first action everywhere.
  uint64_t seed = 31;
  for (;; ++seed) {
    ASSERT_LT(seed, 80u) << "no random model with interior first actions";
    TdmpcModel<double> m = RandomModel(2, 1, seed, 0.3);
    ReturnSolvers<double> s(config, ReturnNetworksOf(m));
    Mat z;
    m.Encode(batch.obs[0], nn::ForwardContext{}, &z);
    bool interior = true;
    for (int n = 0; n < z.cols(); ++n) {
      interior = interior && SolvePolished(&s.At(1, 0.9), z.col(n)).head(2).cwiseAbs().minCoeff() < 0.9;
    }
    if (interior) break;
  }
  TdmpcModel<double> model = RandomModel(2, 1, seed, 0.3);
  const TdmpcModel<double> frozen(model);
  TdmpcModel<double>::Targets targets;
  Rng trng(6);
  model.ComputeTargets(batch, &trng, &targets);
  // The loss's value: ModelLoss with zero coefficients gives only the z_0 hook's gradient.
  TdmpcConfig off = model.config();
  off.consistency_coef = off.reward_coef = off.value_coef = 0.0;
  Rng mrng(7);
  TdmpcModel<double> m(off, "state", testing::PointEnv().dims(), 2, &mrng);
  m.set_model_parameters(model.model_parameters());
  m.set_pi_parameters(model.pi_parameters());
  PolicyGradientLoss<double> pg(config, &m);
  const double coef = 0.7;
  Mat Z0;  // the unperturbed latents (the frozen critic's inputs)
  Vec pg_grad = Vec::Zero(pg.num_parameters());
  Vec grad = Vec::Zero(m.model_parameters().size());
  std::vector<Mat> zs;
  m.ModelLoss(batch, targets, nullptr, &grad, &zs, [&](const Mat& z0, Mat* dz0) {
    Z0 = z0;
    pg.Compute(z0, 1, coef, dz0, &pg_grad);
  });
  const nn::Index enc = m.encoder_num_parameters();
  grad.tail(grad.size() - enc) += pg_grad.head(grad.size() - enc);
  Vec full(grad.size() + m.pi_parameters().size());
  full << grad, pg_grad.tail(m.pi_parameters().size());
  // The reference: -coef / N sum_n frozen min Q(Z0_n, a*_0(theta, h_theta(o_n))).
  ReturnSolvers<double> solvers(config, ReturnNetworksOf(m));
  TdmpcModel<double> critic(frozen);
  auto loss = [&](const Vec& p) {
    m.set_model_parameters(p.head(grad.size()));
    m.set_pi_parameters(p.tail(m.pi_parameters().size()));
    Mat z;
    m.Encode(batch.obs[0], nn::ForwardContext{}, &z);
    ReturnSolvers<double>::Entry& e = solvers.At(1, m.config().discount);
    double total = 0.0;
    for (int n = 0; n < z.cols(); ++n) {
      const Vec zn = z.col(n);
      const Vec A = SolvePolished(&e, zn);
      Mat q;
      critic.MinQ(Z0.col(n), A.head(2), false, &q);
      total -= coef / z.cols() * q(0, 0);
    }
    return total;
  };
  Vec p0(full.size());
  p0 << m.model_parameters(), m.pi_parameters();
  numdiff::Options fd_options;
  fd_options.step = 1e-5;
  const Vec fd = numdiff::GradientOf(loss, p0, fd_options);
  const numdiff::Comparison c = numdiff::Compare(full, fd);
  EXPECT_LT(c.error, 1e-4) << c;
  EXPECT_GT(full.head(enc).norm(), 1e-4) << "the encoder gets a gradient through z_0";
  // The episode schedule's path (encode, L_pg, the encoder's backward) gives the same gradient.
  m.set_model_parameters(p0.head(grad.size()));
  m.set_pi_parameters(p0.tail(m.pi_parameters().size()));
  DifftopRlConfig episode = config;
  episode.pg_coef = coef;
  PolicyGradientLoss<double> pg_episode(episode, &m);
  Vec g_model = Vec::Zero(grad.size()), g_pi = Vec::Zero(m.pi_parameters().size());
  EpisodePgLoss(episode, &m, &pg_episode, batch.obs[0], 1, &g_model, &g_pi);
  Vec episode_full(full.size());
  episode_full << g_model, g_pi;
  EXPECT_LT((episode_full - full).norm(), 1e-9 * full.norm());
  // pg_into leaves parts out of it: without the encoder, its gradient is zero and the rest unchanged.
  episode.pg_into = {PgTarget::kDynamics, PgTarget::kReward, PgTarget::kQ, PgTarget::kPi};
  g_model.setZero();
  g_pi.setZero();
  EpisodePgLoss(episode, &m, &pg_episode, batch.obs[0], 1, &g_model, &g_pi);
  EXPECT_EQ(g_model.head(enc).norm(), 0.0);
  EXPECT_LT((g_model.tail(grad.size() - enc) - full.segment(enc, grad.size() - enc)).norm(), 1e-9 * full.norm());
}

TEST(PolicyGradientLoss, TheUnrolledGradientReachesPiAndTheDynamicsThroughTheInitializer) {
  // backward unroll with fixed damping is the exact derivative of the solve that ran, which depends on
  // where it starts: pi's rollout along the dynamics. L_pg's gradient (outer critic frozen) against finite
  // differences of the unpolished solve, w.r.t. every problem parameter and the latents.
  DifftopRlConfig config = TightSolve(BackwardMode::kUnroll);
  config.solver.max_iterations = 4;
  config.solver.adaptive_damping = false;
  TdmpcModel<double> model = RandomModel(2, 2, 41, 0.3);
  const TdmpcModel<double> frozen(model);
  TdmpcModel<double> critic(frozen);
  PolicyGradientLoss<double> pg(config, &model);
  Rng rng(8);
  Mat Z0(model.latent_dim(), 2);
  for (int n = 0; n < 2; ++n) Z0.col(n) = RandomVector(model.latent_dim(), &rng);
  const Mat Z0_orig = Z0;
  const double coef = 0.7;
  Mat dZ0;
  Vec grad = Vec::Zero(pg.num_parameters());
  PgStats stats;
  pg.Compute(Z0, 2, coef, &dZ0, &grad, &stats);
  EXPECT_EQ(stats.solver_failures + stats.backward_failures, 0);
  ReturnSolvers<double> solvers(config, ReturnNetworksOf(model));
  auto loss = [&] {
    ReturnSolvers<double>::Entry& e = solvers.At(2, 0.9);
    double total = 0.0;
    for (int n = 0; n < 2; ++n) {
      const Vec z = Z0.col(n);
      e.residual->SetContext(z, Vec());
      Vec A;
      e.optimizer->Solve(z, Vec(), e.residual->PolicyRollout(), &A);
      Mat q;
      critic.MinQ(Z0_orig.col(n), A.head(2), false, &q);
      total -= coef / 2 * q(0, 0);
    }
    return total;
  };
  const numdiff::Comparison cz = numdiff::Compare(dZ0, numdiff::Gradient(&Z0, loss));
  EXPECT_LT(cz.error, 1e-6) << cz;
  Vec theta = ProblemParameters(model);
  const Vec fd = numdiff::Gradient(&theta, [&] {
    SetProblemParameters(theta, &model);
    return loss();
  });
  SetProblemParameters(theta, &model);
  const numdiff::Comparison c = numdiff::Compare(grad, fd);
  EXPECT_LT(c.error, 1e-6) << c;
  const nn::Index pi_n = model.pi_parameters().size();
  EXPECT_GT(grad.tail(pi_n).norm(), 1e-4) << "pi gets a gradient (terminal value and initializer)";
}

TEST(PolicyGradientLoss, TheQScaleDividesLossAndGradientsByTheCriticsMeanMagnitude) {
  TdmpcModel<double> model = RandomModel(2, 2, 51, 0.3);
  Vec theta = model.model_parameters();
  for (const nn::ParameterTensor& t : model.model_tensors()) {
    if (t.name == "q1.5.bias") theta(t.offset) += 5.0;  // critics of magnitude ~5: a scale above 1
  }
  model.set_model_parameters(theta);
  DifftopRlConfig plain = TightSolve(BackwardMode::kImplicitGn);
  plain.backward.implicit_damping = 1.0;
  DifftopRlConfig scaled = plain;
  scaled.pg_scale = PgScale::kQ;
  Rng rng(9);
  Mat Z0(model.latent_dim(), 3);
  for (int n = 0; n < 3; ++n) Z0.col(n) = RandomVector(model.latent_dim(), &rng);
  Mat a, q;
  model.Policy(Z0, Mat(), &a);
  model.MinQ(Z0, a, false, &q);
  const double scale = std::max(1.0, q.cwiseAbs().mean());
  ASSERT_GT(scale, 1.0) << "the test needs critics above 1 in magnitude";
  PolicyGradientLoss<double> pg_plain(plain, &model), pg_scaled(scaled, &model);
  Mat dz_plain, dz_scaled;
  Vec g_plain = Vec::Zero(pg_plain.num_parameters()), g_scaled = g_plain;
  const double l_plain = pg_plain.Compute(Z0, 2, 0.5, &dz_plain, &g_plain);
  const double l_scaled = pg_scaled.Compute(Z0, 2, 0.5, &dz_scaled, &g_scaled);
  EXPECT_NEAR(l_scaled, l_plain / scale, 1e-12 * std::abs(l_plain));
  EXPECT_LT((g_scaled - g_plain / scale).norm(), 1e-10 * g_plain.norm());
  EXPECT_LT((dz_scaled - dz_plain / scale).norm(), 1e-10 * dz_plain.norm());
}

// ---------------------------------------------------------------------------------------------------------
// The agent in the online loop (PointEnv).
using testing::LoopRun;
using testing::WithoutWallTime;

RlConfig TinyConfig() {
  RlConfig c = testing::TinyLoopConfig();
  DifftopRlConfig d;
  d.pg_batch_size = 4;
  d.solver.max_iterations = 3;
  c.difftop = d;
  return c;
}

LoopRun RunLoop(const RlConfig& config, const std::string& dir, int64_t steps, uint64_t seed,
                bool resume = false) {
  return testing::RunLoop("difftop_rl", config, dir, steps, seed, resume);
}

TEST(DifftopRlAgent, IsDeterministicForASeedAndLogsThePgLoss) {
  testing::ScratchDir a, b;
  const LoopRun r1 = RunLoop(TinyConfig(), a.path(), 50, 3);
  const LoopRun r2 = RunLoop(TinyConfig(), b.path(), 50, 3);
  EXPECT_EQ(r1.agent->kind(), "difftop_rl");
  EXPECT_GT(r1.summary.updates, 0);
  EXPECT_EQ(r1.model().model_parameters(), r2.model().model_parameters());
  EXPECT_EQ(r1.model().pi_parameters(), r2.model().pi_parameters());
  EXPECT_EQ(WithoutWallTime(r1.log), WithoutWallTime(r2.log));
  int logged = 0, timed = 0;
  for (const Json& l : r1.log) {
    if (l.contains("pg_loss")) {
      ++logged;
      EXPECT_TRUE(std::isfinite(l["pg_loss"].get<double>()));
      EXPECT_TRUE(l.contains("update_ms"));
      timed += l.contains("act_ms") ? 1 : 0;  // the LM planner's time per action (not in seed episodes)
    }
  }
  EXPECT_GT(logged, 0);
  EXPECT_GT(timed, 0);
}

TEST(DifftopRlAgent, ResultsDoNotDependOnTheThreadCount) {
  testing::ScratchDir a, b;
  RlConfig config = TinyConfig();
  config.model.mlp_dim = 64;  // wide enough for the layers to split their work
  config.train.batch_size = 64;
  config.difftop->pg_batch_size = 16;
  const int before = ComputeThreads();
  SetComputeThreads(1);
  const LoopRun one = RunLoop(config, a.path(), 40, 7);
  SetComputeThreads(2);
  const LoopRun two = RunLoop(config, b.path(), 40, 7);
  SetComputeThreads(before);
  EXPECT_EQ(one.model().model_parameters(), two.model().model_parameters());
  EXPECT_EQ(one.model().pi_parameters(), two.model().pi_parameters());
  EXPECT_EQ(WithoutWallTime(one.log), WithoutWallTime(two.log));
}

TEST(DifftopRlAgent, ThePgLossChangesTheTrainingAndTheAblationsRun) {
  testing::ScratchDir a, b, c;
  RlConfig no_pg = TinyConfig();
  no_pg.difftop->pg_loss = false;
  RlConfig mppi = TinyConfig();
  mppi.difftop->planner = RlPlannerKind::kMppi;
  const LoopRun with = RunLoop(TinyConfig(), a.path(), 30, 3);
  const LoopRun without = RunLoop(no_pg, b.path(), 30, 3);
  const LoopRun with_mppi = RunLoop(mppi, c.path(), 30, 3);
  EXPECT_NE(with.model().model_parameters(), without.model().model_parameters());
  EXPECT_NE(with.model().model_parameters(), with_mppi.model().model_parameters());
  for (const Json& l : without.log) EXPECT_FALSE(l.contains("pg_loss"));
  EXPECT_EQ(dynamic_cast<const TdmpcAgent&>(*with_mppi.agent).lm_planner(), nullptr);
}

// One update from the same model, batch and stream, with and without the PG loss: pg_into decides which
// parameters the PG gradient changes. No gradient clip: a global clip would couple the parts.
TEST(DifftopRlAgent, PgIntoLimitsThePgGradientToTheListedParts) {
  RlConfig base = TinyConfig();
  base.train.optimizer.grad_clip_norm = 0.0;
  testing::PointEnv env;
  const auto update = [&](const DifftopRlConfig& d) {
    auto agent = std::make_unique<TdmpcAgent>(base.model, base.planner, base.train, d, "state", env.dims(), 2, 5);
    // Nonzero critics and rewards (their last layers start at zero, where Q has no action gradient).
    Rng init(3);
    const Eigen::VectorXf theta = agent->model().model_parameters();
    agent->model().set_model_parameters(theta + 0.3f * RandomVector(theta.size(), &init).cast<float>());
    ReplayBuffer buffer(env.dims(), 2, 1000, agent->replay_sampling());
    for (int tag = 0; tag < 4; ++tag) buffer.Add(testing::TaggedEpisode(tag, 10));
    Rng rng(11);
    agent->Update(&buffer, 100, &rng);
    return agent;
  };
  DifftopRlConfig off = *base.difftop;
  off.pg_loss = false;
  const auto none = update(off);
  const auto all = update(*base.difftop);
  DifftopRlConfig listed = *base.difftop;
  listed.pg_into = {PgTarget::kEncoder, PgTarget::kDynamics, PgTarget::kReward, PgTarget::kQ, PgTarget::kPi};
  EXPECT_EQ(update(listed)->model().model_parameters(), all->model().model_parameters()) << "absent = every part";
  EXPECT_EQ(update(listed)->model().pi_parameters(), all->model().pi_parameters());
  // The model's parameters by part, [encoder, dynamics, reward, q1 q2] (TdmpcModel::model_tensors).
  std::map<PgTarget, std::pair<nn::Index, nn::Index>> span;  // part -> (offset, size)
  for (const nn::ParameterTensor& t : none->model().model_tensors()) {
    const std::string head = t.name.substr(0, t.name.find('.'));
    const PgTarget part = head == "encoder"    ? PgTarget::kEncoder
                          : head == "dynamics" ? PgTarget::kDynamics
                          : head == "reward"   ? PgTarget::kReward
                                               : PgTarget::kQ;
    auto [it, fresh] = span.try_emplace(part, t.offset, 0);
    it->second.second = t.offset + t.size() - it->second.first;
  }
  ASSERT_EQ(span.size(), 4u);
  for (const PgTarget into : {PgTarget::kEncoder, PgTarget::kDynamics, PgTarget::kReward, PgTarget::kQ,
                              PgTarget::kPi}) {
    DifftopRlConfig d = *base.difftop;
    d.pg_into = {into};
    const auto one = update(d);
    const Eigen::VectorXf theta = one->model().model_parameters(), theta0 = none->model().model_parameters();
    for (const auto& [part, s] : span) {
      const float diff = (theta.segment(s.first, s.second) - theta0.segment(s.first, s.second)).norm();
      if (part == into) {
        EXPECT_GT(diff, 0.0f) << EnumName(into) << " takes the PG gradient";
      } else {
        EXPECT_EQ(diff, 0.0f) << EnumName(part) << " changed with pg_into [" << EnumName(into) << "]";
      }
    }
    const float pi_diff = (one->model().pi_parameters() - none->model().pi_parameters()).norm();
    if (into == PgTarget::kPi) {
      EXPECT_GT(pi_diff, 0.0f) << "pi takes the PG gradient";
    } else if (into != PgTarget::kQ) {  // pi's own loss reads the updated critics
      EXPECT_EQ(pi_diff, 0.0f) << "pi changed with pg_into [" << EnumName(into) << "]";
    }
  }
}

// pg_schedule: episode (the authors' code): one step of an Adam of its own per collected episode from
// pg_start on, no PG term in the updates; deterministic, and a stopped run resumes to the same weights.
TEST(DifftopRlAgent, TheEpisodeScheduleStepsOncePerEpisodeFromPgStart) {
  RlConfig config = TinyConfig();
  config.difftop->pg_schedule = PgSchedule::kEpisode;
  config.difftop->pg_start = 30;
  config.loop.eval_every = 30;
  testing::ScratchDir a, b, c, d;
  const LoopRun r1 = RunLoop(config, a.path(), 60, 3);
  const LoopRun r2 = RunLoop(config, b.path(), 60, 3);
  EXPECT_EQ(r1.model().model_parameters(), r2.model().model_parameters());
  EXPECT_EQ(WithoutWallTime(r1.log), WithoutWallTime(r2.log));
  int stepped = 0;
  for (const Json& l : r1.log) {
    EXPECT_FALSE(l.contains("pg_loss")) << "no PG term in the updates";
    const bool has = l.contains("episode_pg_loss");
    EXPECT_EQ(has, l["env_step"].get<int64_t>() >= 30 && l.contains("model_loss")) << l.dump();
    if (has) {
      ++stepped;
      EXPECT_TRUE(std::isfinite(l["episode_pg_loss"].get<double>()));
      EXPECT_EQ(l["episode_pg_failures"].get<int>(), 0);
    }
  }
  EXPECT_GT(stepped, 0);
  RlConfig off = config;
  off.difftop->pg_loss = false;
  const LoopRun without = RunLoop(off, c.path(), 60, 3);
  EXPECT_NE(without.model().model_parameters(), r1.model().model_parameters());
  RunLoop(config, d.path(), 40, 3);
  const LoopRun resumed = RunLoop(config, d.path(), 60, 3, /*resume=*/true);
  EXPECT_EQ(resumed.model().model_parameters(), r1.model().model_parameters());
  EXPECT_EQ(resumed.model().pi_parameters(), r1.model().pi_parameters());
}

TEST(DifftopRlConfig, PgIntoErrorsNameTheProblem) {
  const auto load = [](const std::string& into) {
    return LoadYamlString<DifftopRlConfig>("pg_into: " + into + "\n", "difftop.yaml", "difftop");
  };
  EXPECT_EQ(load("[encoder, dynamics]").pg_into->size(), 2u);
  EXPECT_FALSE(LoadYamlString<DifftopRlConfig>("pg_loss: true\n", "difftop.yaml", "difftop").pg_into);
  for (const auto& [text, expected] : {std::pair{"[]", "non-empty"}, {"[pi, pi]", "twice"}, {"[critic]", "critic"}}) {
    try {
      load(text);
      ADD_FAILURE() << text << " loaded";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("difftop.yaml"), std::string::npos) << e.what();
    }
  }
  try {
    LoadYamlString<DifftopRlConfig>("pg_grad_clip_norm: 10\n", "difftop.yaml", "difftop");
    ADD_FAILURE() << "a clip for the update schedule loaded";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("pg_schedule: episode"), std::string::npos) << e.what();
  }
  EXPECT_EQ(LoadYamlString<DifftopRlConfig>("pg_schedule: episode\npg_start: 48000\n", "d.yaml", "difftop")
                .pg_start.value(),
            48000);
  // Left out, they write no text: the configs (and suite fingerprints) made before them are unchanged.
  for (const char* key : {"pg_into", "pg_schedule", "pg_start", "pg_grad_clip_norm"})
    EXPECT_EQ(ToYaml(DifftopRlConfig{}).find(key), std::string::npos) << key;
}

TEST(DifftopRlAgent, AStoppedRunResumedEqualsTheUninterruptedRun) {
  testing::ScratchDir full, split;
  RlConfig config = TinyConfig();
  config.loop.eval_every = 30;
  const LoopRun uninterrupted = RunLoop(config, full.path(), 60, 5);
  RunLoop(config, split.path(), 40, 5);
  const LoopRun resumed = RunLoop(config, split.path(), 60, 5, /*resume=*/true);
  EXPECT_TRUE(resumed.summary.resumed);
  EXPECT_EQ(resumed.summary.updates, uninterrupted.summary.updates);
  EXPECT_EQ(uninterrupted.model().model_parameters(), resumed.model().model_parameters());
  EXPECT_EQ(uninterrupted.model().pi_parameters(), resumed.model().pi_parameters());
  EXPECT_EQ(uninterrupted.model().target_parameters(), resumed.model().target_parameters());
  std::vector<Json> stopped_log = resumed.log;
  ASSERT_EQ(stopped_log.size(), uninterrupted.log.size());
  for (Json& l : stopped_log) {
    if (l["env_step"] == 40) {
      EraseKeys(&l, {"eval_return", "eval_success", "eval_success_once"});
    }
  }
  EXPECT_EQ(WithoutWallTime(stopped_log), WithoutWallTime(uninterrupted.log));
}

TEST(DifftopRlAgent, ShippedConfigsAreTdmpcsPlusTheDifftopSection) {
  // A fair comparison: DiffTOP-RL's configs have exactly TD-MPC's model, MPPI, training and loop.
  for (const auto& [difftop, tdmpc] : {std::pair{"difftop_rl", "tdmpc"},
                                       {"difftop_rl_dmc_cartpole", "tdmpc_dmc_cartpole"},
                                       {"difftop_rl_no_pg", "tdmpc"},
                                       {"difftop_rl_mppi", "tdmpc"},
                                       {"difftop_rl_pg_episode", "tdmpc"},
                                       {"difftop_rl_dmc_cartpole_pg_scale_q", "tdmpc_dmc_cartpole"},
                                       {"difftop_rl_paper", "tdmpc_paper"}}) {
    const std::string dir = RepoRoot() + "/rl/configs/";
    const RlConfig d = LoadYamlFile<RlConfig>(dir + difftop + ".yaml", "rl");
    RlConfig t = LoadYamlFile<RlConfig>(dir + tdmpc + ".yaml", "rl");
    ASSERT_TRUE(d.difftop.has_value()) << difftop;
    EXPECT_FALSE(t.difftop.has_value()) << tdmpc;
    t.difftop = d.difftop;
    EXPECT_EQ(ToYaml(d), ToYaml(t)) << difftop;
  }
}

TEST(DifftopRlConfig, OffsetsLeftOutAreTheRewardBoundsOfTheActionRepeat) {
  const std::string dir = RepoRoot() + "/rl/configs/";
  // The shipped configs leave them out; resolved, they are the values the committed runs were made with
  // (results/rl: 2 and 200 on reach at action repeat 2, 8 and 800 on cartpole at 8).
  for (const auto& [name, reward, value] :
       {std::tuple{"difftop_rl", 2.0, 200.0}, {"difftop_rl_dmc_cartpole", 8.0, 800.0},
        {"difftop_rl_dmc_cartpole_pg_scale_q", 8.0, 800.0}}) {
    RlConfig c = LoadYamlFile<RlConfig>(dir + name + ".yaml", "rl");
    ASSERT_TRUE(c.difftop.has_value()) << name;
    EXPECT_FALSE(c.difftop->residual.reward_offset.has_value()) << name;
    ResolveRlConfig(&c);
    EXPECT_EQ(c.difftop->residual.reward_offset, reward) << name;
    EXPECT_EQ(c.difftop->residual.value_offset, value) << name;  // rounded: exactly 200, not 199.99...
    const RlConfig again = [&] { RlConfig x = c; ResolveRlConfig(&x); return x; }();
    EXPECT_EQ(ToYaml(again), ToYaml(c)) << name;
  }
  // Reacher's action repeat 4 and another discount; stated offsets are kept.
  RlConfig c = LoadYamlFile<RlConfig>(dir + "difftop_rl.yaml", "rl");
  c.loop.action_repeat = 4;
  c.model.discount = 0.9;
  ResolveRlConfig(&c);
  EXPECT_EQ(c.difftop->residual.reward_offset, 4.0);
  EXPECT_EQ(c.difftop->residual.value_offset, 40.0);
  RlConfig stated = LoadYamlFile<RlConfig>(dir + "difftop_rl.yaml", "rl");
  stated.difftop->residual.reward_offset = 3.5;
  ResolveRlConfig(&stated);
  EXPECT_EQ(stated.difftop->residual.reward_offset, 3.5);
  EXPECT_EQ(stated.difftop->residual.value_offset, 350.0);
  // A TD-MPC config has nothing to resolve.
  RlConfig tdmpc = LoadYamlFile<RlConfig>(dir + "tdmpc.yaml", "rl");
  const std::string before = ToYaml(tdmpc);
  ResolveRlConfig(&tdmpc);
  EXPECT_EQ(ToYaml(tdmpc), before);
}

TEST(ReturnResidual, OffsetsLeftOutAreOneControlStepsBounds) {
  ToyReturn toy;
  ReturnResidual<double> residual(toy.networks(), 3, 0.9, ReturnResidualConfig{});
  EXPECT_EQ(residual.reward_offset(), 1.0);
  EXPECT_NEAR(residual.value_offset(), 10.0, 1e-12);
}

TEST(DifftopRlAgent, ATdmpcCheckpointIsNotADifftopRlOne) {
  testing::ScratchDir dir;
  RlConfig config = TinyConfig();
  testing::PointEnv env;
  auto tdmpc = MakeRlAgent("tdmpc", config, "state", env.dims(), 2, 1);
  auto difftop = MakeRlAgent("difftop_rl", config, "state", env.dims(), 2, 1);
  {
    CheckpointWriter w(dir.Path("c.h5"));
    tdmpc->Save(&w);
    w.Commit();
  }
  CheckpointReader r(dir.Path("c.h5"));
  EXPECT_THROW(difftop->Load(r), DataError);
}

}  // namespace
}  // namespace difftop
