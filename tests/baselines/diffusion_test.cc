// Diffusion Policy: it overfits a tiny dataset (the DDIM samples reproduce the demonstrated chunks, with
// either denoiser), sampling is a pure function of the Reset seed, save / load gives identical actions in
// every observation mode, training is deterministic for a seed, the trainer writes its files with the EMA
// state, it serves as a base policy, and the errors name the problem.
#include "baselines/diffusion.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>

#include "learning/base_policy.h"
#include "core/errors.h"
#include "core/json_io.h"
#include "core/paths.h"
#include "tests/baselines/baselines_testing.h"
#include "tests/baselines/episode_testing.h"

namespace difftop {
namespace {

using testing::EpisodeObservations;
using testing::ErrorOf;
using testing::LoadAs;
using testing::LoadBase;
using testing::TrainAs;
using ::testing::HasSubstr;
using testing::ToyDemoOptions;
using testing::WriteToyDemos;

// A config small enough to train in a second or two; encoders sized for the toy data.
DiffusionConfig SmallConfig() {
  DiffusionConfig c;
  c.encoder.latent_dim = 16;
  c.encoder.state.hidden_dims = {64};
  c.encoder.image.image_size = 16;
  c.encoder.image.channels = 8;
  c.encoder.image.kernels = {3, 3};
  c.encoder.image.strides = {2, 1};
  c.encoder.image.random_shift_pad = 1;
  c.encoder.pointnet.point_dims = {16, 32};
  c.denoiser.timestep_embed_dim = 16;
  c.denoiser.mlp.hidden_dims = {128, 128};
  c.denoiser.unet.down_dims = {16, 32};
  c.denoiser.unet.kernel_size = 3;
  c.denoiser.unet.n_groups = 4;
  c.n_obs = 2;
  c.horizon = 4;
  c.n_action_steps = 2;
  c.train.steps = 200;
  c.train.batch_size = 16;
  c.train.optimizer.lr = 1e-3;
  c.train.optimizer.schedule = {};
  c.train.use_ema = false;
  c.train.log_every = 50;
  c.train.val_every = 0;
  c.train.val_fraction = 0.0;
  return c;
}

std::unique_ptr<DiffusionPolicy> MakePolicy(const DiffusionConfig& c, const std::string& mode,
                                            const DemoDataset& data) {
  return std::make_unique<DiffusionPolicy>(
      c, MakePolicyMetadata("diffusion", "", mode, data, "toy_task", "name: toy_task\n"));
}

// Mean squared error between DDIM samples and the demonstrated chunks over every train sample.
double SampleError(DiffusionPolicy* policy, const DemoDataset& data, uint64_t seed) {
  DemoBatch batch;
  data.FillBatch(data.train_samples(), &batch);
  Rng rng(seed);
  const Eigen::MatrixXf chunks = policy->Sample(batch.obs, &rng);
  return static_cast<double>((chunks - batch.actions).squaredNorm()) / static_cast<double>(chunks.size());
}

class DiffusionTest : public testing::ScratchDirTest {};

TEST_F(DiffusionTest, OverfitsATinyDatasetWithEitherDenoiser) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.rgb = false, .points = false});
  for (const DenoiserKind kind : {DenoiserKind::kMlp, DenoiserKind::kUnet}) {
    DiffusionConfig c = SmallConfig();
    c.denoiser.kind = kind;
    c.train.steps = 2000;
    c.train.optimizer.lr = 3e-3;
    c.train.optimizer.schedule = {nn::LrScheduleKind::kCosine, 50, c.train.steps, 0.0};
    const DemoDataset data(path, DiffusionPolicy::DatasetOptions(c, "state"));
    auto policy = MakePolicy(c, "state", data);
    policy->set_normalizers(data.FitObsNormalizers(nn::Normalizer::Kind::kMeanStd));
    const double loss_before = EvaluateLoss(data, data.train_samples(), 64, policy.get());
    const double error_before = SampleError(policy.get(), data, 1);
    TrainOptions run;
    run.progress = false;
    policy->Train(data, run);
    const double loss_after = EvaluateLoss(data, data.train_samples(), 64, policy.get());
    const double error_after = SampleError(policy.get(), data, 1);
    // Measured: loss 1.56 -> 0.011 (mlp), 1.34 -> 0.0075 (unet); sample MSE 0.68 -> 0.0011, 0.61 -> 0.0012.
    EXPECT_LT(loss_after, loss_before / 20) << EnumName(kind) << ": loss " << loss_before << " -> " << loss_after;
    EXPECT_LT(error_after, error_before / 50)
        << EnumName(kind) << ": sample MSE " << error_before << " -> " << error_after;
    EXPECT_LT(error_after, 1e-2) << EnumName(kind);
  }
}

TEST_F(DiffusionTest, SamplingIsAPureFunctionOfTheResetSeed) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.rgb = false, .points = false});
  DiffusionConfig c = SmallConfig();
  c.train.steps = 30;
  c.eta = 0.5;  // noise at every step too
  const DemoDataset data(path, DiffusionPolicy::DatasetOptions(c, "state"));
  auto policy = MakePolicy(c, "state", data);
  TrainOptions run;
  run.progress = false;
  policy->Train(data, run);
  const std::vector<Observation> obs = EpisodeObservations(path, 2);
  auto episode = [&](uint64_t seed) {
    policy->Reset(seed);
    std::vector<Eigen::VectorXf> actions;
    for (const Observation& o : obs) actions.push_back(policy->Act(o));
    return actions;
  };
  const auto a = episode(5), b = episode(5), other = episode(6);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, other);
  // The first chunk is Sample() of the first window (o_0 repeated) with Rng(seed).
  ObsBatch window;
  window.Resize(data.dims(), 1, 2);
  SetObsFrame(obs[0], data.dims(), 0, 0, &window);
  SetObsFrame(obs[0], data.dims(), 0, 1, &window);
  Rng rng(5);
  const Eigen::MatrixXf chunk = policy->Sample(window, &rng);
  EXPECT_EQ(a[0], chunk.block(0, 0, 3, 1).cwiseMax(-1.0f).cwiseMin(1.0f));
  EXPECT_EQ(a[1], chunk.block(3, 0, 3, 1).cwiseMax(-1.0f).cwiseMin(1.0f));
}

TEST_F(DiffusionTest, AnObservationFarOutsideTheDemonstrationsStillGivesFiniteActions) {
  // Regression (standard suite, stack_cube state, seeds 100017 / 100019 / 100041): a state dimension that
  // hardly moves in the demonstrations (the base's orientation, std 5e-5) was scaled by 18000; when the
  // policy knocked the base over it became 3672 standard deviations, the denoiser's epsilon grew with
  // every DDIM step and the chunk became NaN ("non-finite action"). Normalized observations are now
  // clamped to +-ObsNormalizers::kClip.
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.rgb = false, .points = false});
  DiffusionConfig c = SmallConfig();
  const DemoDataset data(path, DiffusionPolicy::DatasetOptions(c, "state"));
  auto policy = MakePolicy(c, "state", data);
  policy->set_normalizers(data.FitObsNormalizers(nn::Normalizer::Kind::kMeanStd));
  TrainOptions run;
  run.progress = false;
  policy->Train(data, run);
  std::vector<Observation> obs = EpisodeObservations(path, 1);
  for (Observation& o : obs) o.state.array() += 1e30f;  // far outside, yet finite
  policy->Reset(3);
  for (const Observation& o : obs) EXPECT_TRUE(policy->Act(o).allFinite());
}

TEST_F(DiffusionTest, SaveLoadGivesIdenticalActionsInEveryMode) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path);
  for (const std::string mode : {"state", "rgb", "pointcloud"}) {
    DiffusionConfig c = SmallConfig();
    c.train.steps = 20;
    c.train.use_ema = true;
    if (mode == "state") c.denoiser.kind = DenoiserKind::kUnet;
    const DemoDataset data(path, DiffusionPolicy::DatasetOptions(c, mode));
    auto policy = MakePolicy(c, mode, data);
    TrainOptions run;
    run.progress = false;
    policy->Train(data, run);
    const std::string dir = Path("ckpt_" + mode);
    policy->Save(dir);
    const std::unique_ptr<DiffusionPolicy> loaded = LoadAs<DiffusionPolicy>(dir);
    EXPECT_EQ(loaded->observation_mode(), mode);
    EXPECT_EQ(loaded->action_dim(), 3);
    EXPECT_EQ(loaded->denoiser().kind(), EnumName(c.denoiser.kind));
    EXPECT_EQ(loaded->GetParameters(), policy->GetParameters());
    const std::vector<Observation> obs = EpisodeObservations(path, 1);
    policy->Reset(7);
    loaded->Reset(7);
    for (const Observation& o : obs) {
      const Eigen::VectorXf a = policy->Act(o), b = loaded->Act(o);
      ASSERT_EQ(a.size(), 3);
      EXPECT_EQ(a, b) << mode;
      EXPECT_LE(a.cwiseAbs().maxCoeff(), 1.0f);
    }
  }
}

TEST_F(DiffusionTest, TrainingIsDeterministicForASeed) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.points = false});
  auto train = [&](uint64_t seed, const std::string& dir) {
    DiffusionConfig c = SmallConfig();
    c.train.steps = 30;
    c.train.seed = seed;
    c.train.val_fraction = 0.25;
    c.train.val_every = 10;
    c.train.log_every = 10;
    c.train.use_ema = true;
    const DemoDataset data(path, DiffusionPolicy::DatasetOptions(c, "rgb"));
    auto policy = MakePolicy(c, "rgb", data);
    TrainOptions run;
    run.progress = false;
    run.out_dir = dir;
    policy->Train(data, run);
    return std::make_pair(policy->GetParameters(), ReadFile(dir + "/train_log.jsonl"));
  };
  const auto a = train(3, Path("a")), b = train(3, Path("b")), c = train(4, Path("c"));
  EXPECT_EQ(a.first, b.first);
  EXPECT_EQ(a.second, b.second);
  EXPECT_NE(a.first, c.first);
}

TEST_F(DiffusionTest, ValidationLossIsAFixedFunctionOfTheWeights) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.rgb = false, .points = false});
  const DiffusionConfig c = SmallConfig();
  const DemoDataset data(path, DiffusionPolicy::DatasetOptions(c, "state"));
  auto policy = MakePolicy(c, "state", data);
  // The same per-sample noise whatever the batching.
  const double whole = EvaluateLoss(data, data.train_samples(), 64, policy.get());
  EXPECT_DOUBLE_EQ(EvaluateLoss(data, data.train_samples(), 64, policy.get()), whole);
  EXPECT_NEAR(EvaluateLoss(data, data.train_samples(), 5, policy.get()), whole, 1e-6 * whole);
  // Training mode draws from the given Rng instead.
  DemoBatch batch;
  data.FillBatch(data.train_samples(), &batch);
  Rng r1(1), r2(2);
  EXPECT_NE(policy->Loss(batch, {true, &r1}, nullptr), policy->Loss(batch, {true, &r2}, nullptr));
}

TEST_F(DiffusionTest, TrainerWritesConfigLogAndCheckpointWithEmaState) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.episodes = 5, .rgb = false, .points = false});
  const std::string out = Path("run");
  TrainRequest request;
  request.obs_mode = "state";
  request.demos_path = path;
  request.out_dir = out;
  request.task_name = "toy_task";
  request.task_config_yaml = "name: toy_task\n";
  request.steps = 40;
  request.progress = false;
  request.config_path = Path("diffusion.yaml");
  {
    DiffusionConfig c = SmallConfig();
    c.train.val_fraction = 0.2;
    c.train.val_every = 20;
    c.train.log_every = 10;
    c.train.use_ema = true;
    c.train.optimizer.schedule = {nn::LrScheduleKind::kCosine, 5, 1000, 0.0};
    std::ofstream(request.config_path) << ToYaml(c);
  }
  TrainSummary summary;
  const std::unique_ptr<DiffusionPolicy> policy = TrainAs<DiffusionPolicy>(request, &summary);
  EXPECT_EQ(summary.steps, 40);
  EXPECT_TRUE(std::isfinite(summary.final_val_loss));
  EXPECT_EQ(policy->config().train.optimizer.schedule.total_steps, 40);
  const YAML::Node run = YAML::LoadFile(out + "/config.yaml");
  EXPECT_EQ(run["policy"].as<std::string>(), "diffusion");
  const DiffusionConfig back = LoadYamlNode<DiffusionConfig>(run["config"], out + "/config.yaml", "config");
  EXPECT_EQ(back.train.steps, 40);
  EXPECT_EQ(back.denoiser.mlp.hidden_dims, (std::vector<int>{128, 128}));
  const std::vector<Json> log = ReadJsonLines(out + "/train_log.jsonl");
  ASSERT_EQ(log.size(), 4u);
  EXPECT_TRUE(log[3].contains("val_loss"));
  const CheckpointReader r(CheckpointPath(out));
  const PolicyMetadata m = ReadPolicyMetadata(r);
  EXPECT_EQ(m.policy_kind, "diffusion");
  EXPECT_EQ(m.train_seeds, (std::vector<uint64_t>{500, 501, 502, 503, 504}));
  EXPECT_THAT(r.ListNetworks(), ::testing::UnorderedElementsAre("encoder", "denoiser", "train_weights"));
  // The policy acts with the EMA weights, which differ from the training weights after 40 steps.
  nn::Ema<float> ema(policy->GetParameters(), policy->config().train.ema);
  r.ReadEma("train", policy->parameter_tensors(), &ema);
  EXPECT_EQ(ema.optimization_step(), 40);
  EXPECT_EQ(ema.weights(), policy->GetParameters());
  nn::Vector<float> train_weights;
  r.ReadParameters("train_weights", policy->parameter_tensors(), &train_weights);
  EXPECT_NE(train_weights, policy->GetParameters());
  EXPECT_EQ(LoadAs<DiffusionPolicy>(out)->GetParameters(), policy->GetParameters());
}

TEST_F(DiffusionTest, ServesAsABasePolicy) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.rgb = false, .points = false});
  DiffusionConfig c = SmallConfig();
  c.train.steps = 10;
  const DemoDataset data(path, DiffusionPolicy::DatasetOptions(c, "state"));
  auto policy = MakePolicy(c, "state", data);
  TrainOptions run;
  run.progress = false;
  policy->Train(data, run);
  policy->Save(Path("diffusion"));
  CopyCheckpointDir(Path("diffusion"), Path("dependent/base"));
  std::unique_ptr<ChunkedPolicy> base = LoadBase(Path("dependent/base")).policy;
  ASSERT_EQ(base->kind(), "diffusion");
  EXPECT_THAT(Policies().base_names(), ::testing::Contains("diffusion"));
  const std::vector<Observation> obs = EpisodeObservations(path, 0);
  const std::deque<Observation> history(obs.begin(), obs.begin() + 3);
  base->Reset(4);
  const Eigen::MatrixXf chunk = base->PredictChunkFrom(history);
  EXPECT_EQ(chunk.rows(), 3);
  EXPECT_EQ(chunk.cols(), 4);
  base->Reset(4);
  EXPECT_EQ(base->PredictChunkFrom(history), chunk);
  policy->Reset(4);
  EXPECT_EQ(policy->PredictChunkFrom(history), chunk);
}

TEST_F(DiffusionTest, ErrorsNameTheProblem) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.rgb = false});
  TrainRequest request;
  request.obs_mode = "state";
  request.demos_path = path;
  request.task_name = "lift_cube";
  request.steps = 1;
  request.progress = false;
  request.config_path = Path("diffusion.yaml");
  std::ofstream(request.config_path) << ToYaml(SmallConfig());
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<DiffusionPolicy>(request); }),
              HasSubstr("holds demonstrations of task 'toy_task', not 'lift_cube'"));
  request.task_name = "toy_task";
  request.base_dir = Path("somewhere");
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<DiffusionPolicy>(request); }), HasSubstr("takes no base policy"));
  request.base_dir.clear();
  std::ofstream(request.config_path) << "num_inference_steps: 200\n";
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<DiffusionPolicy>(request); }),
              HasSubstr("num_inference_steps (200) must not exceed noise.num_train_timesteps (100)"));
  std::ofstream(request.config_path)
      << "horizon: 6\nn_action_steps: 2\ndenoiser:\n  kind: unet\n  unet: {down_dims: [8, 16, 32]}\n";
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<DiffusionPolicy>(request); }),
              HasSubstr("diffusion.yaml:5:9: the unet's 3 levels halve the horizon 2 times"));
  std::ofstream(request.config_path) << "denoiser: {mlp: {widths: [3]}}\n";
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<DiffusionPolicy>(request); }),
              HasSubstr("unknown key 'widths' in diffusion.denoiser.mlp"));
  std::ofstream(request.config_path) << "noise: {prediction_type: v_prediction}\n";
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<DiffusionPolicy>(request); }), HasSubstr("epsilon, sample"));
  EXPECT_THAT(ErrorOf<DataError>([&] { LoadAs<DiffusionPolicy>(Path("nowhere")); }),
              HasSubstr("checkpoint.h5"));
}

TEST(DiffusionConfig, ShippedDefaultLoads) {
  const DiffusionConfig c = LoadYamlFile<DiffusionConfig>(Policies().DefaultConfigPath("diffusion"), "diffusion");
  EXPECT_EQ(c.horizon, 16);
  EXPECT_EQ(c.n_obs, 2);
  EXPECT_EQ(c.n_action_steps, 8);
  EXPECT_EQ(c.noise.num_train_timesteps, 100);
  EXPECT_EQ(c.noise.beta_schedule, BetaSchedule::kSquaredCosCapV2);
  EXPECT_EQ(c.num_inference_steps, 10);
  EXPECT_EQ(c.eta, 0.0);
  EXPECT_TRUE(c.train.use_ema);
  EXPECT_EQ(c.train.optimizer.schedule.total_steps, c.train.steps);
  // The file restates the struct's defaults.
  EXPECT_EQ(ToYaml(c), ToYaml(DiffusionConfig{}));
}

}  // namespace
}  // namespace difftop
