// RL compute per action and per update (docs/rl.md, issue 16: "compute per action, LM vs MPPI"): one planned
// action of DiffTOP-RL's LM planner and of TD-MPC's MPPI, and one update of each agent, at the CPU-sized
// configs (rl/configs/difftop_rl.yaml: TD-MPC's networks, MPPI 4 x 128 samples, LM 5 iterations, PG on 32
// of the batch's 128), reach's sizes (state 13 + proprio 6, 4 actions), the full horizon 5, one thread.
// The networks get random weights (at initialization the reward and critics' last layers are zero, which
// makes every return flat and every LM solve stop at once).
// Run: ./build/difftop_bench --benchmark_filter=rl/ --benchmark_repetitions=5
// --benchmark_report_aggregates_only
#include <benchmark/benchmark.h>

#include "core/paths.h"
#include "core/yaml_io.h"
#include "rl/rl_config.h"

namespace difftop {
namespace {

ObsDims ReachDims() {
  ObsDims d;
  d.proprio_dim = 6;
  d.state_dim = 13;
  return d;
}

std::unique_ptr<TdmpcAgent> Agent(bool difftop, RlPlannerKind planner) {
  RlConfig config = LoadYamlFile<RlConfig>(RepoRoot() + "/rl/configs/difftop_rl.yaml", "rl");
  config.difftop->planner = planner;
  config.train.horizon_schedule = {5, 5, 0};
  auto agent = difftop ? std::make_unique<TdmpcAgent>(config.model, config.planner, config.train,
                                                      *config.difftop, "state", ReachDims(), 4, 1)
                       : std::make_unique<TdmpcAgent>(config.model, config.planner, config.train, "state",
                                                      ReachDims(), 4, 1);
  Rng rng(2);
  auto randomize = [&](Eigen::VectorXf v) {
    for (Eigen::Index i = 0; i < v.size(); ++i) v(i) += static_cast<float>(rng.Normal(0.0, 0.05));
    return v;
  };
  agent->model().set_model_parameters(randomize(agent->model().model_parameters()));
  agent->model().set_pi_parameters(randomize(agent->model().pi_parameters()));
  return agent;
}

Observation RandomObservation(Rng* rng) {
  Observation o;
  o.proprio = Eigen::VectorXf::Random(6);
  o.state = Eigen::VectorXf::Random(13);
  (void)rng;
  return o;
}

void Act(benchmark::State& state, RlPlannerKind planner) {
  std::unique_ptr<TdmpcAgent> agent = Agent(true, planner);
  Rng rng(3);
  const Observation obs = RandomObservation(&rng);
  int64_t step = 20000;
  for (auto _ : state) {
    Rng act(static_cast<uint64_t>(step));
    benchmark::DoNotOptimize(agent->Act(obs, step++, false, false, &act));
  }
}
void BM_RlActLm(benchmark::State& state) { Act(state, RlPlannerKind::kLm); }
void BM_RlActMppi(benchmark::State& state) { Act(state, RlPlannerKind::kMppi); }

void Update(benchmark::State& state, bool difftop) {
  std::unique_ptr<TdmpcAgent> agent = Agent(difftop, RlPlannerKind::kLm);
  ReplayBuffer buffer(ReachDims(), 4, 100000);
  Rng rng(4);
  for (int e = 0; e < 20; ++e) {
    RlEpisode ep;
    ep.obs.Resize(ReachDims(), 21, 1);
    for (int t = 0; t <= 20; ++t) SetObsFrame(RandomObservation(&rng), ReachDims(), t, 0, &ep.obs);
    ep.actions = Eigen::MatrixXf::Random(4, 20);
    ep.rewards = Eigen::VectorXf::Random(20).cwiseAbs();
    buffer.Add(std::move(ep));
  }
  uint64_t u = 0;
  for (auto _ : state) {
    Rng r(u++);
    benchmark::DoNotOptimize(agent->Update(&buffer, 20000, &r));
  }
}
void BM_RlUpdateTdmpc(benchmark::State& state) { Update(state, false); }
void BM_RlUpdateDifftop(benchmark::State& state) { Update(state, true); }

BENCHMARK(BM_RlActLm)->Name("rl/act/lm")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RlActMppi)->Name("rl/act/mppi")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RlUpdateTdmpc)->Name("rl/update/tdmpc")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RlUpdateDifftop)->Name("rl/update/difftop_rl")->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace difftop
