// DiffTOP's solver on the problem Theseus was measured on (toolchain.md, "The peer to beat"): H = 5,
// na = 4, nz = 32, dynamics MLP 36-256-256-32 ELU, cost sum_t ||W z_t - g||^2 + 0.1 ||a_t||^2, exactly
// 10 LM iterations, batch 1, one thread; networks in float32, Ceres in double. Theseus 0.2.3 takes
// 76 ms (forward), 157 ms (forward + implicit backward), 201 ms (forward + unrolled backward) on this
// machine kind.
//   ./build/difftop_bench --benchmark_filter=theseus_problem
//   ./build/difftop_bench --benchmark_filter=difftop_solver
#include <benchmark/benchmark.h>

#include <optional>
#include <thread>

#include "core/parallel.h"
#include "policy/trajectory_optimizer.h"

namespace difftop {
namespace {

struct BenchProblem {
  LatentModelConfig config;
  std::unique_ptr<LatentModel<float>> model;
  Eigen::VectorXf z0, c, a_init;
};

// nz, hidden width, na.
BenchProblem MakeProblem(int nz, int hidden, int na) {
  BenchProblem p;
  LatentModelConfig& c = p.config;
  c.latent_dim = nz;
  c.action_dim = na;
  c.horizon = 5;
  c.residual_dim = nz + na;
  c.dynamics.hidden_dims = {hidden, hidden};
  c.dynamics.activation = nn::Activation::kELU;
  c.residual_dynamics = false;
  c.terminal_cost = true;
  c.gamma = 1.0;
  c.cost.hidden_dims = {};
  Rng rng(1);
  nn::Sequential<float> dynamics = nn::MakeMlp<float>(nz + na, nz, c.dynamics, &rng);
  // The cost as one linear layer: r = [W z - g; sqrt(0.1) a].
  nn::Sequential<float> cost = nn::MakeMlp<float>(nz + na, nz + na, c.cost, &rng);
  Eigen::VectorXf theta = Eigen::VectorXf::Zero(cost.num_parameters());
  Eigen::Map<Eigen::MatrixXf> W(theta.data(), nz + na, nz + na);
  for (int i = 0; i < nz; ++i) {
    for (int j = 0; j < nz; ++j) W(i, j) = static_cast<float>(rng.Normal() / std::sqrt(nz));
  }
  for (int i = 0; i < na; ++i) W(nz + i, nz + i) = std::sqrt(0.1f);
  for (int i = 0; i < nz; ++i) theta[(nz + na) * (nz + na) + i] = static_cast<float>(-2.0 - rng.Normal());  // -g
  cost.set_parameters(theta);
  p.model = std::make_unique<LatentModel<float>>(c, std::move(dynamics), std::move(cost));
  p.z0 = Eigen::VectorXf::Zero(nz);
  for (int i = 0; i < nz; ++i) p.z0[i] = static_cast<float>(rng.Normal());
  p.c = Eigen::VectorXf::Zero(0);
  p.a_init = Eigen::VectorXf::Zero(c.num_actions());
  return p;
}

SolverConfig TenIterations() {
  SolverConfig s;
  s.max_iterations = 10;  // tolerances 0: exactly 10 iterations
  s.damping = 1e-2;
  return s;
}

// mode: the backward measured with the solve (none: the forward solve alone).
void Run(benchmark::State& state, int nz, int hidden, int na, std::optional<BackwardMode> mode) {
  BenchProblem p = MakeProblem(nz, hidden, na);
  BackwardConfig b;
  b.mode = mode.value_or(BackwardMode::kImplicitGn);
  TrajectoryOptimizer<float> opt(p.model.get(), TenIterations(), b);
  Eigen::VectorXf a, grad = Eigen::VectorXf::Zero(p.model->num_parameters()), dz0, dc;
  const Eigen::VectorXf dL_da = Eigen::VectorXf::Ones(p.config.num_actions());
  double flops = 0.0;
  int iterations = 0, accepted = 0;
  for (auto _ : state) {
    const SolveSummary s = opt.Solve(p.z0, p.c, p.a_init, &a);
    iterations = s.iterations;
    accepted = s.successful_steps;
    flops += opt.last_solve_flops();
    if (mode) opt.Backward(dL_da, &grad, &dz0, &dc);
    benchmark::DoNotOptimize(a.data());
  }
  state.counters["lm_iterations"] = iterations;
  state.counters["accepted"] = accepted;
  state.counters["solve_MFLOP"] = flops / state.iterations() / 1e6;
  // Solve FLOPs over the total time: a lower bound on the achieved rate when a backward is included.
  state.counters["solve_GFLOPs"] = benchmark::Counter(flops / 1e9, benchmark::Counter::kIsRate);
}

void BM_TheseusForward(benchmark::State& s) { Run(s, 32, 256, 4, std::nullopt); }
void BM_TheseusImplicit(benchmark::State& s) { Run(s, 32, 256, 4, BackwardMode::kImplicitGn); }
void BM_TheseusImplicitExact(benchmark::State& s) { Run(s, 32, 256, 4, BackwardMode::kImplicitExact); }
void BM_TheseusUnroll(benchmark::State& s) { Run(s, 32, 256, 4, BackwardMode::kUnroll); }
void BM_TheseusTruncated(benchmark::State& s) { Run(s, 32, 256, 4, BackwardMode::kTruncated); }
void BM_PaperScaleImplicit(benchmark::State& s) { Run(s, 50, 512, 7, BackwardMode::kImplicitGn); }
BENCHMARK(BM_TheseusImplicit)->Name("theseus_problem/solve_implicit_backward")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TheseusForward)->Name("theseus_problem/solve_forward_only")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TheseusUnroll)->Name("theseus_problem/solve_unroll_backward")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TheseusTruncated)->Name("theseus_problem/solve_truncated5_backward")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TheseusImplicitExact)->Name("theseus_problem/solve_implicit_exact_backward")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PaperScaleImplicit)
    ->Name("difftop_solver/paper_scale_nz50_h512_na7_implicit")
    ->Unit(benchmark::kMillisecond);

// Batch-64 throughput on 1 and 2 threads (solve + implicit backward per problem, the gradients summed over
// the batch as DiffTopPolicy's training step does), on the process's pool (SetComputeThreads).
void BM_Batch64(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  SetComputeThreads(threads);
  BenchProblem p = MakeProblem(32, 256, 4);
  BatchTrajectoryOptimizer<float> batch(p.model.get(), TenIterations(), BackwardConfig{}, /*num_threads=*/0);
  std::vector<Eigen::VectorXf> z0(64), c(64, p.c), init(64, p.a_init), a, dz0;
  Eigen::VectorXf grad_sum;
  Rng rng(2);
  for (auto& z : z0) {
    z = Eigen::VectorXf(p.config.latent_dim);
    for (int i = 0; i < z.size(); ++i) z[i] = static_cast<float>(rng.Normal());
  }
  std::vector<SolveSummary> summaries;
  auto loss = [](int, const Eigen::VectorXf& x) { return Eigen::VectorXf(x); };
  for (auto _ : state) {
    batch.SolveAndBackward(z0, c, init, &a, &summaries, loss, nullptr, &dz0, nullptr, nullptr, &grad_sum);
    benchmark::DoNotOptimize(grad_sum.data());
  }
  state.counters["problems_per_s"] = benchmark::Counter(64.0 * state.iterations(), benchmark::Counter::kIsRate);
  SetComputeThreads(1);
}
BENCHMARK(BM_Batch64)
    ->Name("difftop_solver/batch64_implicit")
    ->Arg(1)
    ->Arg(2)
    ->ArgName("threads")
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace difftop

namespace difftop {
namespace {
// The backward pass alone (after one solve), per mode.
void BackwardOnly(benchmark::State& state, BackwardMode mode) {
  BenchProblem p = MakeProblem(32, 256, 4);
  BackwardConfig b;
  b.mode = mode;
  TrajectoryOptimizer<float> opt(p.model.get(), TenIterations(), b);
  Eigen::VectorXf a, grad = Eigen::VectorXf::Zero(p.model->num_parameters()), dz0, dc;
  opt.Solve(p.z0, p.c, p.a_init, &a);
  const Eigen::VectorXf dL_da = Eigen::VectorXf::Ones(p.config.num_actions());
  for (auto _ : state) {
    opt.Backward(dL_da, &grad, &dz0, &dc);
    benchmark::DoNotOptimize(grad.data());
  }
}
BENCHMARK_CAPTURE(BackwardOnly, implicit_gn, BackwardMode::kImplicitGn)
    ->Name("theseus_problem/backward_only_implicit")->Unit(benchmark::kMicrosecond);
}  // namespace
}  // namespace difftop
