// Simulation benchmarks: one physics step, and whole 10 Hz control steps (physics substeps + rendering
// + point cloud) of lift_cube in each observation mode.
//   ./build/difftop_bench --benchmark_filter=physics_step
//   ./build/difftop_bench --benchmark_filter=control_step
#include <benchmark/benchmark.h>

#include "envs/env.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

TaskConfig BenchConfig(int width, int num_points) {
  TaskConfig c = LoadTaskConfig("lift_cube");
  c.cameras.resize(1);
  c.cameras[0].width = c.cameras[0].height = width;
  c.pointcloud.num_points = num_points;
  return c;
}

void BM_PhysicsStep(benchmark::State& state) {
  Env env(MakeTask(BenchConfig(84, 1024)), EnvOptions{});
  env.Reset(0);
  World& world = env.scene().world();
  for (auto _ : state) world.Step();
  state.counters["steps_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_PhysicsStep)->Name("physics_step/lift_cube_240hz")->Unit(benchmark::kMicrosecond);

void ControlStep(benchmark::State& state, std::vector<std::string> modes, int width) {
  EnvOptions options;
  options.observations = std::move(modes);
  Env env(MakeTask(BenchConfig(width, 1024)), options);
  env.Reset(0);
  Eigen::VectorXf action = Eigen::VectorXf::Zero(env.action_dim());
  int t = 0;
  for (auto _ : state) {
    // A slow circle keeps the gripper moving; reset before the step budget runs out.
    action[0] = static_cast<float>(0.3 * std::cos(0.2 * t));
    action[1] = static_cast<float>(0.3 * std::sin(0.2 * t));
    StepResult r = env.Step(action);
    benchmark::DoNotOptimize(r.observation.points.data());
    if (r.done || ++t >= env.horizon_steps() - 1) {
      state.PauseTiming();
      env.Reset(static_cast<uint64_t>(t));
      t = 0;
      state.ResumeTiming();
    }
  }
  state.counters["steps_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

BENCHMARK_CAPTURE(ControlStep, state, std::vector<std::string>{"state"}, 84)
    ->Name("control_step/state")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(ControlStep, rgb84, std::vector<std::string>{"rgb"}, 84)
    ->Name("control_step/rgb_84x84")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(ControlStep, rgbd84_pc1024, std::vector<std::string>{"rgb", "pointcloud"}, 84)
    ->Name("control_step/rgbd_84x84_pointcloud_1024")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(ControlStep, rgbd128_pc1024, std::vector<std::string>{"rgb", "pointcloud"}, 128)
    ->Name("control_step/rgbd_128x128_pointcloud_1024")->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace difftop
