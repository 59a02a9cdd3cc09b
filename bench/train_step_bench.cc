// Training-step benchmarks: one optimizer step of every policy, as the training loop takes it
// (learning/trainer.h TrainingSteps: FillBatch, Loss with its gradient, the Adam step, SetParameters, the
// EMA), with the shipped default config of the policy (batch as configured) on every observation mode.
//   train_step/<policy>_<obs>/threads:<n>   policy: bc, bc_rnn, residual, ibc, diffusion, difftop
//                                           obs: state, rgb, pointcloud; n: SetComputeThreads (and
//                                           DiffTOP's `threads` key) = 1 or 2
// Data: three lift_cube expert episodes recorded once per process into a temporary file, with every
// observation mode (the real shapes: proprio 6, state, one 84 x 84 camera, 512 points). Residual and
// DiffTOP train on an untrained default base (BC), as `difftop train --base` would on a trained one: the
// base's chunks are cached before the first step and cost nothing per step.
// Counters: ms/step (wall clock, the mean), ms/step_min (the fastest step), samples/s (batch windows per second), FLOP/step and GFLOP/s, with the
// FLOPs counted from the layer shapes (core/nn/flops.h; per policy in StepFlops below; docs/benchmarks.md).
// Run: ./build/difftop_bench --benchmark_filter=train_step/   (scripts/train_step_table.sh: with the peer)
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "apps/policies.h"
#include "baselines/bc.h"
#include "baselines/bc_rnn.h"
#include "baselines/diffusion.h"
#include "baselines/ibc.h"
#include "baselines/residual.h"
#include "core/demo_file.h"
#include "core/nn/flops.h"
#include "core/parallel.h"
#include "core/yaml_io.h"
#include "envs/env.h"
#include "learning/trainer.h"
#include "policy/difftop_policy.h"
#include "tasks/demos.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

constexpr char kTask[] = "lift_cube";
constexpr int kEpisodes = 3;

// The demonstration file (every mode) and the task's recorded YAML; the file is removed at exit.
struct BenchDemos {
  std::string path;
  std::string task_yaml;
  ~BenchDemos() {
    std::error_code ec;
    std::filesystem::remove(path, ec);
  }
};

const BenchDemos& Demos() {
  static const BenchDemos demos = [] {
    BenchDemos d;
    d.path = (std::filesystem::temp_directory_path() /
              ("difftop_train_step_bench_" + std::to_string(getpid()) + ".h5"))
                 .string();
    const TaskConfig config = LoadTaskConfig(kTask);
    d.task_yaml = RecordedTaskYaml(config);
    const std::vector<std::string> modes = {"state", "rgb", "pointcloud"};
    EnvOptions options;
    options.observations = modes;
    Env env(MakeTask(config), options);
    DemoWriter writer(d.path, kTask, d.task_yaml);
    for (uint64_t seed = 0; seed < kEpisodes; ++seed) writer.Write(RunExpertEpisode(&env, seed, modes));
    writer.Finish(kEpisodes, 0);
    return d;
  }();
  return demos;
}

// ---- FLOPs per step (see docs/benchmarks.md) ----

// Columns of the encoder's network for `windows` windows: PointNet's shared MLP runs on every point of
// every frame, the other encoders on one column per window.
nn::Index EncoderColumns(const Encoder<float>& enc, nn::Index windows) {
  return enc.kind() == EncoderKind::kPointNet ? windows * enc.n_obs() * enc.dims().num_points : windows;
}
double EncoderTrainFlops(const Encoder<float>& enc, nn::Index windows) {
  return nn::TrainFlops(enc.network(), EncoderColumns(enc, windows));
}

// The MLP denoiser applies every module once per sample (time embedding, FiLM generators, layers, out):
// 2 x its weights per sample forward, backward twice that; elementwise work is not counted.
double DenoiserTrainFlops(const Denoiser<float>& d, nn::Index batch) {
  if (d.kind() != "mlp") throw std::invalid_argument("train_step: FLOPs are counted for the mlp denoiser only");
  double weights = 0.0;
  for (const nn::ParameterTensor& t : d.parameter_tensors()) {
    if (t.shape.size() == 2) weights += static_cast<double>(t.size());
  }
  return 3.0 * 2.0 * weights * static_cast<double>(batch);
}

// DiffTOP: the encoder (train, and forward on the B K target windows), the latent dynamics over K steps
// (train), and the solver's own count (TrajectoryOptimizer::last_solve_flops: the network products of the
// primal and tangent passes of every Ceres evaluation) summed over one batch solved from the base's chunks
// at the initial weights. Not counted: Ceres' own linear algebra and the implicit backward (so DiffTOP's
// GFLOP/s is a lower bound).
double DiffTopStepFlops(DiffTopPolicy* policy, const DemoDataset& data, int batch_size) {
  const DiffTopConfig& c = policy->config();
  Rng rng(c.train.seed);
  const std::unique_ptr<Encoder<float>> enc =
      MakeEncoder<float>(c.encoder, policy->observation_mode(), data.dims(), c.n_obs, &rng);  // the policy's init
  const int H = c.model.horizon, K = c.dyn_steps > 0 ? std::min(c.dyn_steps, H) : H;
  double flops = EncoderTrainFlops(*enc, batch_size);
  if (c.w_dyn > 0.0) {
    flops += nn::ForwardFlops(enc->network(), EncoderColumns(*enc, static_cast<nn::Index>(batch_size) * K));
    flops += K * nn::TrainFlops(policy->model().dynamics(), batch_size);
  }
  DemoBatch batch;
  const std::vector<SampleIndex>& train = data.train_samples();
  std::vector<SampleIndex> samples;
  for (int b = 0; b < batch_size; ++b) samples.push_back(train[b % train.size()]);
  data.FillBatch(samples, &batch, false);
  ObsBatch obs = batch.obs;
  policy->normalizers().Apply(&obs);
  Encoder<float>::Workspace ws;
  Eigen::MatrixXf Z;
  enc->Encode(obs, {}, &Z, &ws);
  const Eigen::MatrixXf A0 = policy->InitialChunks(batch.obs, &batch.samples, &rng);
  TrajectoryOptimizer<float> solver(&policy->model(), c.solver, c.backward);
  const Eigen::VectorXf latent = Eigen::VectorXf::Zero(c.model.cvae_dim);
  Eigen::VectorXf a_star;
  for (int b = 0; b < batch_size; ++b) {
    solver.Solve(Z.col(b), latent, A0.col(b), &a_star);
    flops += solver.last_solve_flops();
  }
  return flops;
}

double StepFlops(LearnedPolicy* policy, const DemoDataset& data, int batch_size) {
  const nn::Index B = batch_size;
  if (const auto* p = dynamic_cast<const BcPolicy*>(policy)) {
    return EncoderTrainFlops(p->encoder(), B) + nn::TrainFlops(p->head(), B);
  }
  if (const auto* p = dynamic_cast<const ResidualPolicy*>(policy)) {
    return EncoderTrainFlops(p->encoder(), B) + nn::TrainFlops(p->head(), B);
  }
  if (const auto* p = dynamic_cast<const BcRnnPolicy*>(policy)) {
    const nn::Index frames = B * p->config().seq_len;
    return EncoderTrainFlops(p->encoder(), frames) + nn::TrainFlops(p->rnn(), frames) +
           nn::TrainFlops(p->head(), frames);
  }
  if (const auto* p = dynamic_cast<const IbcPolicy*>(policy)) {
    // The energy's first layer takes the features' product once per sample (Sequential::ForwardShared).
    return EncoderTrainFlops(p->encoder(), B) +
           nn::SharedInputTrainFlops(p->energy(), p->encoder().latent_dim(), B, p->config().num_counter_examples + 1);
  }
  if (const auto* p = dynamic_cast<const DiffusionPolicy*>(policy)) {
    return EncoderTrainFlops(p->encoder(), B) + DenoiserTrainFlops(p->denoiser(), B);
  }
  if (auto* p = dynamic_cast<DiffTopPolicy*>(policy)) return DiffTopStepFlops(p, data, batch_size);
  throw std::invalid_argument("train_step: no FLOP count for policy " + policy->kind());
}

// ---- The benchmark ----

template <class P>
void TrainStep(benchmark::State& state, const std::string& obs_mode) {
  const int threads = static_cast<int>(state.range(0));
  const BenchDemos& demos = Demos();
  typename P::Config config = LoadYamlFile<typename P::Config>(Policies().DefaultConfigPath(P::kKind), P::kKind);
  if constexpr (std::is_same_v<P, DiffTopPolicy>) config.threads = threads;
  BasePolicy base;
  if (registry_internal::UsesBase<P>(config)) {
    DemoDatasetOptions probe;
    probe.obs_mode = obs_mode;
    const DemoDataset any(demos.path, probe);
    base = Policies().MakeDefaultBase(MakePolicyMetadata("", "", obs_mode, any, kTask, demos.task_yaml));
  }
  const DemoDataset data(demos.path, P::DatasetOptions(config, obs_mode, base.policy.get()));
  auto policy = std::make_unique<P>(config, MakePolicyMetadata(P::kKind, "", obs_mode, data, kTask, demos.task_yaml),
                                    std::move(base));
  policy->PrepareForTraining(data);
  SetComputeThreads(threads);
  const int batch = config.train.batch_size;
  const double flops = StepFlops(policy.get(), data, batch);
  TrainingSteps steps(config.train, data, policy.get());
  const std::string label = std::string("train_step ") + P::kKind;
  int64_t step = 0;
  steps.Step(++step, label);  // untimed: the first touch of every buffer
  double seconds = 0.0, fastest = std::numeric_limits<double>::infinity();
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    steps.Step(++step, label);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    state.SetIterationTime(s);
    seconds += s;
    fastest = std::min(fastest, s);
  }
  SetComputeThreads(1);
  const double n = static_cast<double>(state.iterations());
  state.counters["ms/step"] = 1e3 * seconds / n;
  state.counters["ms/step_min"] = 1e3 * fastest;  // the fastest step (the peer reports its fastest too)
  state.counters["samples/s"] = batch * n / seconds;
  state.counters["FLOP/step"] = flops;
  state.counters["GFLOP/s"] = flops * n / seconds * 1e-9;
  state.counters["batch"] = batch;
  state.counters["parameters"] = static_cast<double>(policy->parameter_groups().num_parameters());
}

template <class P>
void Register(const std::string& policy) {
  for (const std::string obs : {"state", "rgb", "pointcloud"}) {
    benchmark::RegisterBenchmark(("train_step/" + policy + "_" + obs).c_str(),
                                 [obs](benchmark::State& state) { TrainStep<P>(state, obs); })
        ->ArgName("threads")
        ->Arg(1)
        ->Arg(2)
        ->UseManualTime()
        ->Unit(benchmark::kMillisecond);
  }
}

const bool kRegistered = [] {
  Register<BcPolicy>("bc");
  Register<BcRnnPolicy>("bc_rnn");
  Register<ResidualPolicy>("residual");
  Register<IbcPolicy>("ibc");
  Register<DiffusionPolicy>("diffusion");
  Register<DiffTopPolicy>("difftop");
  return true;
}();

}  // namespace
}  // namespace difftop
