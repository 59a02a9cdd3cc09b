// The optimization layer against finite differences of the FULL solve (double networks), in every
// backward mode: implicit_exact at converged optima (with residuals that stay large, and with actions
// at a bound), implicit_gn exactly at a zero-residual optimum and to its approximation error otherwise,
// unroll exactly for a fixed number of LM iterations, truncated exactly against the unroll of the
// tail of the same trajectory. Plus: the recorded Ceres steps are clamp(x + delta_LM), numerical failure
// falls back to the initial actions, and batched solves equal serial ones bit for bit.
#include "policy/trajectory_optimizer.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <functional>
#include <limits>

#include "core/numdiff.h"
#include "core/parallel.h"

namespace difftop {
namespace {

using Mat = Eigen::MatrixXd;
using Vec = Eigen::VectorXd;

LatentModelConfig SmallConfig() {
  LatentModelConfig c;
  c.latent_dim = 4;
  c.action_dim = 2;
  c.horizon = 3;
  c.cvae_dim = 2;
  c.residual_dim = 3;
  c.dynamics.hidden_dims = {8};
  c.dynamics.activation = nn::Activation::kTanh;
  c.cost.hidden_dims = {8};
  c.cost.activation = nn::Activation::kTanh;
  c.gamma = 0.95;
  c.magnitude_weight = 0.1;
  return c;
}

SolverConfig Converging() {
  SolverConfig s;
  s.max_iterations = 300;
  s.function_tolerance = 1e-16;
  s.gradient_tolerance = 1e-15;
  s.parameter_tolerance = 1e-15;
  return s;
}

// A problem instance with everything the loss can depend on, and a loss L = <w, A*>.
struct Instance {
  LatentModel<double> model;
  Vec z0, c, a_init, w;
};

Instance MakeInstance(const LatentModelConfig& cfg, uint64_t seed, double init_scale = 0.3) {
  Rng rng(seed);
  Instance inst{LatentModel<double>(cfg, &rng), Vec(), Vec(), Vec(), Vec()};
  std::srand(static_cast<unsigned>(seed));
  inst.z0 = Vec::Random(cfg.latent_dim);
  inst.c = Vec::Random(cfg.cvae_dim);
  inst.a_init = init_scale * Vec::Random(cfg.num_actions());
  inst.w = Vec::Random(cfg.num_actions());
  return inst;
}

struct Grads {
  Vec theta, z0, c;
};

// Analytic gradients of L = <w, A*> in a backward mode.
Grads Analytic(Instance& inst, const SolverConfig& solver, const BackwardConfig& backward, Vec* a_star = nullptr,
               SolveSummary* summary = nullptr) {
  TrajectoryOptimizer<double> opt(&inst.model, solver, backward);
  Vec a;
  const SolveSummary s = opt.Solve(inst.z0, inst.c, inst.a_init, &a);
  EXPECT_FALSE(s.numerical_failure) << s.failure;
  Grads g{Vec::Zero(inst.model.num_parameters()), Vec(), Vec()};
  const BackwardSummary b = opt.Backward(inst.w, &g.theta, &g.z0, &g.c);
  EXPECT_TRUE(b.ok) << b.failure;
  if (a_star) *a_star = a;
  if (summary) *summary = s;
  return g;
}

// Newton's method on the stationarity conditions of the free coordinates, from a converged LM solution:
// LM stops when the cost stops changing in double precision, which leaves A* accurate to ~1e-8 only;
// a few exact-Hessian Newton steps make it accurate to ~1e-15, so that finite differences of the
// optimum resolve to ~1e-6 of the gradient.
void Polish(const Instance& inst, Vec* a) {
  TrajectoryResidual<double> r(&inst.model);
  r.SetContext(inst.z0, inst.c);
  r.SetAnchor(inst.a_init);  // the solve's anchor (used with magnitude_reference: init)
  const int n = static_cast<int>(a->size());
  for (int it = 0; it < 4; ++it) {
    Vec R;
    Mat J, H;
    r.Evaluate(*a, &R, &J);
    const Vec g = J.transpose() * R;
    r.TangentBackward(*a, Mat::Identity(n, n), J, R.replicate(1, n), &H, nullptr, nullptr, nullptr);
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

// Central differences (core/numdiff.h, step h) of L(A*(.)) w.r.t. theta, z0 and c, re-solving from the
// same initial actions (polished with Newton steps when `polish`: the implicit modes' reference is the
// exact optimum).
Grads Numeric(Instance& inst, const SolverConfig& solver, double h, bool polish = false) {
  auto loss = [&]() {
    TrajectoryOptimizer<double> opt(&inst.model, solver, BackwardConfig{});
    Vec a;
    opt.Solve(inst.z0, inst.c, inst.a_init, &a);
    if (polish) Polish(inst, &a);
    return inst.w.dot(a);
  };
  auto diff = [&](Vec* x, const std::function<void()>& apply) {
    const Vec g = numdiff::Gradient(
        x,
        [&] {
          apply();
          return loss();
        },
        {.step = h});
    apply();  // back at the unperturbed point
    return g;
  };
  Vec theta = inst.model.parameters();
  Grads g;
  g.theta = diff(&theta, [&] { inst.model.set_parameters(theta); });
  g.z0 = diff(&inst.z0, [] {});
  g.c = diff(&inst.c, [] {});
  return g;
}

// Relative to the largest entry of `want`, even below 1.
numdiff::Comparison Compare(const Vec& got, const Vec& want) { return numdiff::Compare(got, want, 1e-12); }
double RelError(const Vec& got, const Vec& want) { return Compare(got, want).error; }
double Cosine(const Vec& a, const Vec& b) { return a.dot(b) / (a.norm() * b.norm()); }

void ExpectGradsClose(const Grads& got, const Grads& want, double rel) {
  EXPECT_LE(RelError(got.theta, want.theta), rel) << "dL/dtheta: " << Compare(got.theta, want.theta);
  EXPECT_LE(RelError(got.z0, want.z0), rel) << "dL/dz0: " << Compare(got.z0, want.z0);
  EXPECT_LE(RelError(got.c, want.c), rel) << "dL/dc: " << Compare(got.c, want.c);
}

BackwardConfig Mode(BackwardMode mode, int truncated = 5) {
  BackwardConfig b;
  b.mode = mode;
  b.truncated_steps = truncated;
  return b;
}

TEST(TrajectoryOptimizer, RecordedStepsAreProjectedLevenbergSteps) {
  Instance inst = MakeInstance(SmallConfig(), 1);
  SolverConfig s;
  s.max_iterations = 10;
  TrajectoryOptimizer<double> opt(&inst.model, s, Mode(BackwardMode::kUnroll));
  Vec a;
  const SolveSummary summary = opt.Solve(inst.z0, inst.c, inst.a_init, &a);
  ASSERT_FALSE(summary.numerical_failure);
  EXPECT_EQ(summary.iterations, 10);
  ASSERT_EQ(static_cast<int>(opt.steps().size()), summary.successful_steps);
  ASSERT_GT(summary.successful_steps, 3);
  TrajectoryResidual<double> residual(&inst.model);
  residual.SetContext(inst.z0, inst.c);
  for (std::size_t j = 0; j < opt.steps().size(); ++j) {
    const auto& st = opt.steps()[j];
    Vec R;
    Mat J;
    residual.Evaluate(st.x, &R, &J);
    for (int i = 0; i < J.cols(); ++i) {
      if (st.free[i] == 0) J.col(i).setZero();
    }
    Mat M = J.transpose() * J;
    M.diagonal().array() += st.mu;
    const Vec next = (st.x - M.llt().solve(J.transpose() * R)).cwiseMax(-1.0).cwiseMin(1.0);
    const Vec& recorded = j + 1 < opt.steps().size() ? opt.steps()[j + 1].x : a;
    EXPECT_LE((next - recorded).cwiseAbs().maxCoeff(), 1e-10) << "step " << j;
  }
  EXPECT_LT(summary.final_cost, summary.initial_cost);
}

TEST(TrajectoryOptimizer, ImplicitExactMatchesConvergedSolveWithLargeResiduals) {
  Instance inst = MakeInstance(SmallConfig(), 4);
  Vec a;
  SolveSummary s;
  const Grads got = Analytic(inst, Converging(), Mode(BackwardMode::kImplicitExact), &a, &s);
  // The optimum is interior and the residuals stay large (a learned cost is not zeroed).
  EXPECT_EQ(s.active_bounds, 0);
  EXPECT_GT(s.final_cost, 0.05);
  ExpectGradsClose(got, Numeric(inst, Converging(), 1e-5, true), 1e-5);
}

TEST(TrajectoryOptimizer, ImplicitGaussNewtonIsExactOnlyAtZeroResidual) {
  // Large residuals: implicit_gn is the Gauss-Newton approximation; state how far it is.
  Instance inst = MakeInstance(SmallConfig(), 2);
  const Grads gn = Analytic(inst, Converging(), Mode(BackwardMode::kImplicitGn));
  const Grads exact = Analytic(inst, Converging(), Mode(BackwardMode::kImplicitExact));
  const double cosine = Cosine(gn.theta, exact.theta);
  EXPECT_GT(cosine, 0.5);
  EXPECT_GT(RelError(gn.theta, exact.theta), 1e-3) << "the second-order term should matter here";

  // Zero residual at an interior optimum: a linear cost R_k = Wz z_k + Wa a_k + b with square, invertible
  // Wa has the sequential solution a_k = -Wa^-1 (Wz z_k + b), where implicit_gn is exact.
  LatentModelConfig cfg = SmallConfig();
  cfg.residual_dim = cfg.action_dim;
  cfg.terminal_cost = false;
  cfg.magnitude_weight = 0.0;
  cfg.cost.hidden_dims = {};
  Instance zero = MakeInstance(cfg, 4, 0.0);
  // Scale up Wa (the cost weight's action columns; the weight is stored column-major, out x in) so
  // that the zero-residual actions a_k = -Wa^-1 (Wz z_k + Wc c + b) lie well inside the box.
  Vec theta = zero.model.parameters();
  const Eigen::Index cost_off = zero.model.cost_offset();
  for (int j = cfg.latent_dim; j < cfg.latent_dim + cfg.action_dim; ++j) {
    theta.segment(cost_off + j * cfg.residual_dim, cfg.residual_dim) *= 6.0;
  }
  zero.model.set_parameters(theta);
  Vec a;
  SolveSummary s;
  const Grads got = Analytic(zero, Converging(), Mode(BackwardMode::kImplicitGn), &a, &s);
  ASSERT_LT(s.final_cost, 1e-20);
  ASSERT_EQ(s.active_bounds, 0);
  ExpectGradsClose(got, Numeric(zero, Converging(), 1e-5, true), 1e-5);
}

TEST(TrajectoryOptimizer, ImplicitModesZeroTheGradientOfActionsAtABound) {
  LatentModelConfig cfg = SmallConfig();
  cfg.magnitude_weight = 0.0;
  Instance inst = MakeInstance(cfg, 3);
  // Push the optimum against the box: a large bias on the cost output.
  Vec theta = inst.model.parameters();
  theta.tail(cfg.residual_dim).array() += 3.0;
  inst.model.set_parameters(theta);
  Vec a;
  SolveSummary s;
  const Grads got = Analytic(inst, Converging(), Mode(BackwardMode::kImplicitExact), &a, &s);
  ASSERT_GT(s.active_bounds, 0) << a.transpose();
  ASSERT_LT(s.active_bounds, cfg.num_actions());
  ExpectGradsClose(got, Numeric(inst, Converging(), 1e-5, true), 1e-5);
  // The implicit gradient of the clamped coordinates is zero: L = <e_i, A*> for i at a bound.
  for (int i = 0; i < cfg.num_actions(); ++i) {
    if (std::abs(a[i]) < 1.0) continue;
    inst.w = Vec::Unit(cfg.num_actions(), i);
    const Grads gi = Analytic(inst, Converging(), Mode(BackwardMode::kImplicitExact));
    EXPECT_EQ(gi.theta.cwiseAbs().maxCoeff(), 0.0);
    EXPECT_EQ(gi.z0.cwiseAbs().maxCoeff(), 0.0);
  }
}

// Fixed damping (the unrolled gradient holds each step's damping constant; see the header).
SolverConfig FixedDamping(int iterations) {
  SolverConfig s;
  s.max_iterations = iterations;
  s.adaptive_damping = false;
  s.damping = 1.0;
  return s;
}

// The proximal residual magnitude_weight (a_k - a_init_k) anchors the optimum to the initial chunk; the
// anchor is a constant of the gradient (it moves with neither theta, z0 nor c), which the finite
// differences (re-solving from the same a_init) check in the implicit and the unrolled modes.
TEST(TrajectoryOptimizer, AnchorToTheInitialChunkKeepsGradientsExact) {
  LatentModelConfig cfg = SmallConfig();
  cfg.magnitude_weight = 0.5;
  cfg.magnitude_reference = MagnitudeReference::kInit;
  Instance inst = MakeInstance(cfg, 4);
  Vec a;
  SolveSummary s;
  const Grads got = Analytic(inst, Converging(), Mode(BackwardMode::kImplicitExact), &a, &s);
  EXPECT_EQ(s.active_bounds, 0);
  ExpectGradsClose(got, Numeric(inst, Converging(), 1e-5, true), 1e-5);
  const SolverConfig fixed = FixedDamping(6);
  ExpectGradsClose(Analytic(inst, fixed, Mode(BackwardMode::kUnroll)), Numeric(inst, fixed, 1e-6), 1e-5);
  // A heavier anchor keeps the optimum closer to the initial chunk than the zero-referenced residual.
  LatentModelConfig heavy = cfg;
  heavy.magnitude_weight = 5.0;
  Instance anchored = MakeInstance(heavy, 4);
  heavy.magnitude_reference = MagnitudeReference::kZero;
  Instance to_zero = MakeInstance(heavy, 4);
  Vec a_anchored, a_zero;
  Analytic(anchored, Converging(), Mode(BackwardMode::kImplicitGn), &a_anchored);
  Analytic(to_zero, Converging(), Mode(BackwardMode::kImplicitGn), &a_zero);
  EXPECT_LT((a_anchored - anchored.a_init).norm(), 0.5 * (a_zero - to_zero.a_init).norm());
  EXPECT_LT((a_anchored - anchored.a_init).norm(), (a - inst.a_init).norm());
}

TEST(TrajectoryOptimizer, UnrollMatchesTheFixedIterationSolve) {
  for (uint64_t seed : {5, 6}) {
    Instance inst = MakeInstance(SmallConfig(), seed);
    const SolverConfig s = FixedDamping(10);
    SolveSummary summary;
    Vec a;
    const Grads got = Analytic(inst, s, Mode(BackwardMode::kUnroll), &a, &summary);
    ASSERT_GE(summary.successful_steps, 5);
    ExpectGradsClose(got, Numeric(inst, s, 1e-6), 1e-5);
  }
}

TEST(TrajectoryOptimizer, UnrollHandlesActionsClampedAtTheBound) {
  LatentModelConfig cfg = SmallConfig();
  cfg.magnitude_weight = 0.0;
  Instance inst = MakeInstance(cfg, 3);
  Vec theta = inst.model.parameters();
  theta.tail(cfg.residual_dim).array() += 3.0;
  inst.model.set_parameters(theta);
  const SolverConfig s = FixedDamping(8);
  SolveSummary summary;
  Vec a;
  const Grads got = Analytic(inst, s, Mode(BackwardMode::kUnroll), &a, &summary);
  ASSERT_GT(summary.active_bounds, 0);
  ASSERT_EQ(summary.successful_steps, summary.iterations);
  ExpectGradsClose(got, Numeric(inst, s, 1e-6), 1e-5);
}

TEST(TrajectoryOptimizer, UnrollWithDampedStepsMatchesTheSolve) {
  Instance inst = MakeInstance(SmallConfig(), 7);
  SolverConfig s = FixedDamping(6);
  s.step_size = 0.3;
  const Grads got = Analytic(inst, s, Mode(BackwardMode::kUnroll));
  ExpectGradsClose(got, Numeric(inst, s, 1e-6), 1e-5);
}

TEST(TrajectoryOptimizer, TruncatedEqualsTheUnrollOfTheTrajectoryTail) {
  // With fixed damping and every step accepted, the last k steps of a (m + k)-iteration solve are the
  // k-iteration solve started where the first m ended; truncated(k) is exactly its unrolled gradient.
  Instance inst = MakeInstance(SmallConfig(), 8);
  SolverConfig s = FixedDamping(7);
  const int k = 3;
  Vec a;
  SolveSummary full;
  const Grads truncated = Analytic(inst, s, Mode(BackwardMode::kTruncated, k), &a, &full);
  ASSERT_EQ(full.successful_steps, full.iterations) << "needs every step accepted";
  SolverConfig head = s;
  head.max_iterations = s.max_iterations - k;
  TrajectoryOptimizer<double> opt(&inst.model, head, Mode(BackwardMode::kUnroll));
  Vec a_head;
  opt.Solve(inst.z0, inst.c, inst.a_init, &a_head);
  Instance tail = inst;
  tail.a_init = a_head;
  SolverConfig tail_solver = s;
  tail_solver.max_iterations = k;
  const Grads want = Analytic(tail, tail_solver, Mode(BackwardMode::kUnroll));
  ExpectGradsClose(truncated, want, 1e-10);
  ExpectGradsClose(want, Numeric(tail, tail_solver, 1e-6), 1e-5);
  // Truncating at least as many steps as were taken is the full unroll.
  ExpectGradsClose(Analytic(inst, s, Mode(BackwardMode::kTruncated, 100)), Analytic(inst, s, Mode(BackwardMode::kUnroll)), 1e-12);
}

TEST(TrajectoryOptimizer, ScalarChunkFormWithTheReleasedCodesSettings) {
  LatentModelConfig cfg = SmallConfig();
  cfg.form = CostForm::kScalarChunk;
  cfg.cost.hidden_dims = {8, 8};
  cfg.cost.activation = nn::Activation::kELU;
  Instance inst = MakeInstance(cfg, 9);
  SolverConfig s = FixedDamping(12);  // the released code: 100 iterations, step 3e-5, damping 0.01
  s.adaptive_damping = false;
  s.step_size = 3e-5;
  s.damping = 0.01;
  SolveSummary summary;
  Vec a;
  const Grads got = Analytic(inst, s, Mode(BackwardMode::kTruncated, 5), &a, &summary);
  EXPECT_EQ(summary.successful_steps, 12);
  // With tiny steps the trajectory barely moves: the truncated gradient is 5/12 of the unrolled one
  // to first order; check it against the finite difference of the last 5 steps' solve.
  SolverConfig head = s;
  head.max_iterations = 7;
  TrajectoryOptimizer<double> opt(&inst.model, head, Mode(BackwardMode::kUnroll));
  Vec a_head;
  opt.Solve(inst.z0, inst.c, inst.a_init, &a_head);
  Instance tail = inst;
  tail.a_init = a_head;
  SolverConfig tail_solver = s;
  tail_solver.max_iterations = 5;
  ExpectGradsClose(got, Numeric(tail, tail_solver, 1e-4), 1e-4);
}

TEST(TrajectoryOptimizer, NumericalFailureFallsBackToTheInitialActions) {
  Instance inst = MakeInstance(SmallConfig(), 10);
  inst.z0[0] = std::numeric_limits<double>::quiet_NaN();
  TrajectoryOptimizer<double> opt(&inst.model, SolverConfig{}, Mode(BackwardMode::kImplicitGn));
  Vec a;
  const Vec init = 2.0 * inst.a_init.array().sign().matrix();  // outside the box: projected
  const SolveSummary s = opt.Solve(inst.z0, inst.c, init, &a);
  EXPECT_TRUE(s.numerical_failure);
  EXPECT_THAT(s.failure, ::testing::HasSubstr("non-finite"));
  EXPECT_EQ(a, init.cwiseMax(-1.0).cwiseMin(1.0));
  Vec g = Vec::Zero(inst.model.num_parameters()), gz, gc;
  const BackwardSummary b = opt.Backward(inst.w, &g, &gz, &gc);
  EXPECT_FALSE(b.ok);
  EXPECT_EQ(g.cwiseAbs().maxCoeff(), 0.0);
}

// Every thread set-up gives the serial results, bit for bit: explicit 1, 2 and 3 threads (3: threads started
// for the call) and 0 (the process's pool) at 1 and 2 compute threads; grad_sum is the per-problem
// gradients' sum (in tasks of kProblemsPerTask problems, so equal up to rounding) and the same with or
// without the per-problem outputs.
TEST(TrajectoryOptimizer, BatchOnTwoThreadsEqualsSerial) {
  const LatentModelConfig cfg = SmallConfig();
  Rng rng(11);
  const LatentModel<double> model(cfg, &rng);
  std::vector<Vec> z0, c, init;
  for (int b = 0; b < 9; ++b) {
    z0.push_back(Vec::Random(cfg.latent_dim));
    c.push_back(Vec::Random(cfg.cvae_dim));
    init.push_back(0.5 * Vec::Random(cfg.num_actions()));
  }
  auto loss_grad = [](int b, const Vec& a) { return Vec(a * (b + 1.0)); };
  struct Run {
    std::vector<Vec> a, grads, dz0;
    Vec sum, sum_alone;
  };
  auto run = [&](int threads, int compute_threads) {
    SetComputeThreads(compute_threads);
    BatchTrajectoryOptimizer<double> batch(&model, SolverConfig{}, Mode(BackwardMode::kImplicitGn), threads);
    EXPECT_EQ(batch.num_threads(), threads > 0 ? threads : compute_threads);
    Run r;
    std::vector<SolveSummary> summaries;
    std::vector<Vec> a;
    for (int repeat = 0; repeat < 2; ++repeat) {  // the second call reuses the buffers
      batch.SolveAndBackward(z0, c, init, &r.a, &summaries, loss_grad, &r.grads, &r.dz0, nullptr, nullptr, &r.sum);
    }
    batch.SolveAndBackward(z0, c, init, &a, &summaries, loss_grad, nullptr, nullptr, nullptr, nullptr, &r.sum_alone);
    SetComputeThreads(1);
    return r;
  };
  const Run serial = run(1, 1);
  Vec sum = Vec::Zero(model.num_parameters());
  for (const Vec& g : serial.grads) sum += g;
  EXPECT_LT((serial.sum - sum).cwiseAbs().maxCoeff(), 1e-12 * (1.0 + sum.cwiseAbs().maxCoeff()));
  EXPECT_GT(sum.cwiseAbs().maxCoeff(), 0.0);
  EXPECT_TRUE(serial.sum_alone == serial.sum);
  for (const auto& [threads, compute_threads] : {std::pair{2, 1}, {3, 1}, {0, 1}, {0, 2}, {2, 2}}) {
    const Run r = run(threads, compute_threads);
    for (int b = 0; b < 9; ++b) {
      EXPECT_EQ(r.a[b], serial.a[b]);
      EXPECT_EQ(r.grads[b], serial.grads[b]);
      EXPECT_EQ(r.dz0[b], serial.dz0[b]);
    }
    EXPECT_TRUE(r.sum == serial.sum) << threads << " threads, " << compute_threads << " compute threads";
    EXPECT_TRUE(r.sum_alone == serial.sum);
  }
}

TEST(TrajectoryOptimizer, BatchRejectsABadThreadCount) {
  const LatentModelConfig cfg = SmallConfig();
  Rng rng(11);
  const LatentModel<double> model(cfg, &rng);
  EXPECT_THROW(BatchTrajectoryOptimizer<double>(&model, SolverConfig{}, BackwardConfig{}, -1), std::invalid_argument);
  EXPECT_THROW(BatchTrajectoryOptimizer<double>(&model, SolverConfig{}, BackwardConfig{}, 65), std::invalid_argument);
}

TEST(TrajectoryOptimizer, FloatNetworksAgreeWithDouble) {
  const LatentModelConfig cfg = SmallConfig();
  Rng rng(12);
  LatentModel<double> md(cfg, &rng);
  Rng rng2(12);
  LatentModel<float> mf(cfg, &rng2);
  mf.set_parameters(md.parameters().cast<float>());
  const Vec z0 = Vec::Random(cfg.latent_dim), c = Vec::Random(cfg.cvae_dim), init = Vec::Zero(cfg.num_actions());
  TrajectoryOptimizer<double> od(&md, SolverConfig{}, Mode(BackwardMode::kImplicitGn));
  TrajectoryOptimizer<float> of(&mf, SolverConfig{}, Mode(BackwardMode::kImplicitGn));
  Vec ad;
  Eigen::VectorXf af;
  od.Solve(z0, c, init, &ad);
  of.Solve(z0.cast<float>(), c.cast<float>(), init.cast<float>(), &af);
  EXPECT_LE((ad - af.cast<double>()).cwiseAbs().maxCoeff(), 1e-4);
}

}  // namespace
}  // namespace difftop
