// Policy inference cost on lift_cube's state observations (dims and observations from the real env;
// untrained weights from the shipped default configs, which the cost does not depend on):
//   policy/ms_per_action_<name>: one Act() call, averaged over receding-horizon episodes (a chunk
//     prediction every n_action_steps calls; IBC predicts one action per call);
//   policy/ms_per_chunk_<name>: one chunk prediction (PredictChunkFrom).
//   ./build/difftop_bench --benchmark_filter=policy/
#include <benchmark/benchmark.h>

#include <memory>

#include "apps/policies.h"
#include "baselines/bc.h"
#include "baselines/diffusion.h"
#include "baselines/ibc.h"
#include "core/yaml_io.h"
#include "envs/env.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

// Observations of a lift_cube episode under a slow circular action, and the matching metadata.
struct LiftCubeState {
  PolicyMetadata metadata;
  std::vector<Observation> obs;
};

const LiftCubeState& StateData() {
  static const LiftCubeState data = [] {
    LiftCubeState d;
    EnvOptions options;
    options.observations = {"state"};
    Env env(MakeTask(LoadTaskConfig("lift_cube")), options);
    Observation o = env.Reset(0);
    Eigen::VectorXf action = Eigen::VectorXf::Zero(env.action_dim());
    for (int t = 0; t < 32; ++t) {
      d.obs.push_back(o);
      action[0] = static_cast<float>(0.3 * std::cos(0.2 * t));
      action[1] = static_cast<float>(0.3 * std::sin(0.2 * t));
      o = env.Step(action).observation;
    }
    d.metadata.observation_mode = "state";
    d.metadata.obs_dims.proprio_dim = static_cast<int>(o.proprio.size());
    d.metadata.obs_dims.state_dim = static_cast<int>(o.state.size());
    d.metadata.action_dim = env.action_dim();
    d.metadata.task_name = "lift_cube";
    return d;
  }();
  return data;
}

std::unique_ptr<ChunkedPolicy> MakeBench(const std::string& name, int option) {
  const PolicyMetadata& m = StateData().metadata;
  if (name == "bc")
    return std::make_unique<BcPolicy>(LoadYamlFile<BcConfig>(Policies().DefaultConfigPath("bc"), "bc"), m);
  if (name == "diffusion") {
    DiffusionConfig c = LoadYamlFile<DiffusionConfig>(Policies().DefaultConfigPath("diffusion"), "diffusion");
    c.num_inference_steps = option;
    return std::make_unique<DiffusionPolicy>(c, m);
  }
  IbcConfig c = LoadYamlFile<IbcConfig>(Policies().DefaultConfigPath("ibc"), "ibc");
  c.inference = option == 0 ? IbcInference::kDfo : IbcInference::kLangevin;
  return std::make_unique<IbcPolicy>(c, m);
}

void MsPerAction(benchmark::State& state, std::string name, int option) {
  const std::unique_ptr<ChunkedPolicy> policy = MakeBench(name, option);
  const std::vector<Observation>& obs = StateData().obs;
  policy->Reset(0);
  size_t t = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(policy->Act(obs[t]).data());
    if (++t == obs.size()) t = 0;
  }
}

void MsPerChunk(benchmark::State& state, std::string name, int option) {
  const std::unique_ptr<ChunkedPolicy> policy = MakeBench(name, option);
  const std::vector<Observation>& obs = StateData().obs;
  const std::deque<Observation> history(obs.begin(), obs.begin() + policy->n_obs());
  policy->Reset(0);
  for (auto _ : state) benchmark::DoNotOptimize(policy->PredictChunkFrom(history).data());
}

#define DIFFTOP_POLICY_BENCH(label, name, option)     \
  BENCHMARK_CAPTURE(MsPerAction, label, name, option) \
      ->Name("policy/ms_per_action_" #label)          \
      ->Unit(benchmark::kMillisecond);                \
  BENCHMARK_CAPTURE(MsPerChunk, label, name, option)  \
      ->Name("policy/ms_per_chunk_" #label)           \
      ->Unit(benchmark::kMillisecond)

DIFFTOP_POLICY_BENCH(bc, "bc", 0);
DIFFTOP_POLICY_BENCH(diffusion_ddim10, "diffusion", 10);
DIFFTOP_POLICY_BENCH(diffusion_ddim100, "diffusion", 100);
DIFFTOP_POLICY_BENCH(ibc_dfo16384, "ibc", 0);
DIFFTOP_POLICY_BENCH(ibc_langevin512x100, "ibc", 1);

}  // namespace
}  // namespace difftop
