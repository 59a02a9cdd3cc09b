// DiffTOP's training step (policy/difftop_policy.h) on lift_cube's state observations, the shipped default
// config (policy/configs/difftop.yaml: batch 64, H 8, nz 64) except init: zero (a base policy only adds
// a cached chunk lookup per sample to a training step), on a synthetic batch (random observations, next
// observations and expert chunks; untrained weights, which the cost does not depend on: every solve runs
// its 10 LM iterations):
//   difftop_train/loss_and_gradient/threads:T   one Loss(batch, ctx, &grad) with the gradient, T threads
//                                               (process_cpu_ms: CPU time of all threads per step)
//   difftop_train/batch_solve_backward_serial   the batch's 64 problems, solve + implicit backward one after
//                                               another on one thread: ms_per_problem (the floor: batch x
//                                               ms_per_problem / threads)
//   ./build/difftop_bench --benchmark_filter=difftop_train
#include <benchmark/benchmark.h>

#include <ctime>
#include <memory>

#include "core/parallel.h"
#include "envs/env.h"
#include "perception/encoder_registry.h"
#include "policy/difftop_policy.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

PolicyMetadata LiftCubeStateMetadata() {
  EnvOptions options;
  options.observations = {"state"};
  Env env(MakeTask(LoadTaskConfig("lift_cube")), options);
  const Observation o = env.Reset(0);
  PolicyMetadata m;
  m.observation_mode = "state";
  m.obs_dims.proprio_dim = static_cast<int>(o.proprio.size());
  m.obs_dims.state_dim = static_cast<int>(o.state.size());
  m.action_dim = env.action_dim();
  m.task_name = "lift_cube";
  return m;
}

double ProcessCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

DiffTopConfig BenchConfig(int threads) {
  DiffTopConfig c;  // the shipped defaults (a policy test checks that they agree with difftop.yaml)
  c.init = DiffTopInit::kZero;
  c.threads = threads;
  return c;
}

// B samples of n_obs frames, their next-observation windows (all real) and expert chunks in [-1, 1].
DemoBatch SyntheticBatch(const DiffTopConfig& c, const PolicyMetadata& m, uint64_t seed) {
  const int B = c.train.batch_size, H = c.model.horizon;
  Rng rng(seed);
  auto fill = [&rng](Eigen::MatrixXf* x) {
    for (Eigen::Index i = 0; i < x->size(); ++i) x->data()[i] = static_cast<float>(rng.Normal());
  };
  DemoBatch batch;
  batch.obs.Resize(m.obs_dims, B, c.n_obs);
  fill(&batch.obs.proprio);
  fill(&batch.obs.state);
  batch.next_obs.Resize(m.obs_dims, B * H, c.n_obs);
  fill(&batch.next_obs.proprio);
  fill(&batch.next_obs.state);
  batch.actions.resize(H * m.action_dim, B);
  for (Eigen::Index i = 0; i < batch.actions.size(); ++i) {
    batch.actions.data()[i] = static_cast<float>(rng.Uniform(-1.0, 1.0));
  }
  batch.num_valid_actions.assign(B, H);
  batch.num_valid_next_obs.assign(B, H);
  for (int b = 0; b < B; ++b) batch.samples.push_back({0, b});
  return batch;
}

void BM_LossAndGradient(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  SetComputeThreads(threads);
  const PolicyMetadata m = LiftCubeStateMetadata();
  const DiffTopConfig c = BenchConfig(threads);
  DiffTopPolicy policy(c, m);
  const DemoBatch batch = SyntheticBatch(c, m, 1);
  nn::Vector<float> grad = nn::Vector<float>::Zero(policy.GetParameters().size());
  Rng rng(2);
  double loss = 0.0;
  const double cpu_start = ProcessCpuSeconds();
  for (auto _ : state) {
    grad.setZero();
    loss = policy.Loss(batch, {true, &rng}, &grad);
    benchmark::DoNotOptimize(grad.data());
  }
  // CPU time of all the process's threads per step (the benchmark's CPU column is the main thread's): on a
  // loaded machine, process_cpu_ms / threads bounds what the step would take on idle cores from below.
  state.counters["process_cpu_ms"] = 1e3 * (ProcessCpuSeconds() - cpu_start) / static_cast<double>(state.iterations());
  state.counters["loss"] = loss;
  state.counters["bc"] = policy.LastLossTerms().at("bc");
  state.counters["grad_norm"] = static_cast<double>(grad.norm());  // the last step's (a check, not a timing)
  state.counters["failures"] = policy.LastLossTerms().at("solver_failures");
  SetComputeThreads(1);
}
BENCHMARK(BM_LossAndGradient)
    ->Name("difftop_train/loss_and_gradient")
    ->Arg(1)
    ->Arg(2)
    ->ArgName("threads")
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// The floor: the step's own 64 problems (z_0 = h(o) from the encoder the policy builds first from
// Rng(train.seed), A_init = 0, its BC gradient) solved + differentiated one after another by one optimizer
// with the policy's model; reported per problem. Its bc counter equals the step's (the same solves).
void BM_OneProblem(benchmark::State& state) {
  const PolicyMetadata m = LiftCubeStateMetadata();
  const DiffTopConfig c = BenchConfig(1);
  DiffTopPolicy policy(c, m);
  const DemoBatch batch = SyntheticBatch(c, m, 1);
  Rng enc_rng(c.train.seed);
  const std::unique_ptr<Encoder<float>> encoder = MakeEncoder<float>(c.encoder, "state", m.obs_dims, c.n_obs, &enc_rng);
  Eigen::MatrixXf Z;
  Encoder<float>::Workspace ws;
  encoder->Encode(batch.obs, nn::ForwardContext{}, &Z, &ws);  // the policy's normalizers are the identity
  const int B = c.train.batch_size, n = c.model.horizon * m.action_dim;
  const float scale = static_cast<float>(2.0 * c.w_bc / (static_cast<double>(n) * B));
  TrajectoryOptimizer<float> opt(&policy.model(), c.solver, c.backward);
  const Eigen::VectorXf c0 = Eigen::VectorXf::Zero(0), a_init = Eigen::VectorXf::Zero(n);
  Eigen::VectorXf z0, a, g = Eigen::VectorXf::Zero(policy.model().num_parameters()), gz, gc;
  double iterations = 0.0, flops = 0.0, bc = 0.0;
  for (auto _ : state) {
    bc = 0.0;
    for (int b = 0; b < B; ++b) {
      z0 = Z.col(b);
      iterations += opt.Solve(z0, c0, a_init, &a).iterations;
      flops += opt.last_solve_flops();
      bc += static_cast<double>((a - batch.actions.col(b)).squaredNorm()) / n;
      opt.Backward(Eigen::VectorXf(scale * (a - batch.actions.col(b))), &g, &gz, &gc);
    }
    benchmark::DoNotOptimize(g.data());
  }
  const double problems = static_cast<double>(B) * static_cast<double>(state.iterations());
  state.counters["bc"] = bc / B;
  state.counters["lm_iterations"] = iterations / problems;
  state.counters["solve_MFLOP"] = flops / problems / 1e6;
  state.counters["ms_per_problem"] = benchmark::Counter(problems * 1e-3, benchmark::Counter::kIsRate |
                                                                             benchmark::Counter::kInvert);
}
BENCHMARK(BM_OneProblem)->Name("difftop_train/batch_solve_backward_serial")->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace difftop
