// BC: it overfits a tiny dataset (the loss falls at least 100x), save / load gives identical actions in
// every observation mode, training is deterministic for a seed, the trainer writes its files, and the
// errors name the problem.
#include "baselines/bc.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>

#include "core/errors.h"
#include "core/json_io.h"
#include "core/paths.h"
#include "tests/baselines/baselines_testing.h"

namespace difftop {
namespace {

using testing::ErrorOf;
using testing::LoadAs;
using testing::LoadBase;
using testing::TrainAs;
using ::testing::HasSubstr;
using testing::ToyDemoOptions;
using testing::WriteToyDemos;

// A BC config small enough to train in a second; encoders sized for the toy data.
BcConfig SmallConfig() {
  BcConfig c;
  c.encoder.latent_dim = 16;
  c.encoder.state.hidden_dims = {64};
  c.encoder.image.image_size = 16;
  c.encoder.image.channels = 8;
  c.encoder.image.kernels = {3, 3};
  c.encoder.image.strides = {2, 1};
  c.encoder.image.random_shift_pad = 1;
  c.encoder.pointnet.point_dims = {16, 32};
  c.head.hidden_dims = {128, 128};
  c.n_obs = 2;
  c.horizon = 4;
  c.n_action_steps = 2;
  c.train.steps = 200;
  c.train.batch_size = 16;
  c.train.optimizer.lr = 1e-3;
  c.train.log_every = 50;
  c.train.val_every = 0;
  c.train.val_fraction = 0.0;
  return c;
}

std::unique_ptr<BcPolicy> MakePolicy(const BcConfig& c, const std::string& mode, const DemoDataset& data) {
  return std::make_unique<BcPolicy>(c, MakePolicyMetadata("bc", "", mode, data, "toy_task", "name: toy_task\n"));
}

// The observation sequence of demo episode e, as the environment would give it.
std::vector<Observation> EpisodeObservations(const std::string& path, int e) {
  const DemoEpisode ep = ReadDemoEpisode(path, e);
  std::vector<Observation> out;
  for (int64_t t = 0; t < ep.num_samples(); ++t) {
    Observation o;
    o.proprio = Eigen::Map<const Eigen::VectorXf>(ep.obs.at("agent_pos").f32.data() + t * 6, 6);
    o.state = Eigen::Map<const Eigen::VectorXf>(ep.obs.at("object").f32.data() + t * 4, 4);
    if (ep.obs.count("rgb_front")) {
      const ObsArray& a = ep.obs.at("rgb_front");
      CameraImage img;
      img.name = "front";
      img.intrinsics.height = static_cast<int>(a.step_shape[0]);
      img.intrinsics.width = static_cast<int>(a.step_shape[1]);
      img.rgb.assign(a.u8.begin() + t * a.step_size(), a.u8.begin() + (t + 1) * a.step_size());
      o.images.push_back(img);
    }
    if (ep.obs.count("points")) {
      const ObsArray& a = ep.obs.at("points");
      o.points = Eigen::Map<const Eigen::MatrixXf>(a.f32.data() + t * a.step_size(), 3, a.step_shape[0]);
    }
    out.push_back(o);
  }
  return out;
}

class BcTest : public testing::ScratchDirTest {};

TEST_F(BcTest, OverfitsATinyDatasetInEveryMode) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path);
  for (const std::string mode : {"state", "pointcloud", "rgb"}) {
    BcConfig c = SmallConfig();
    c.train.steps = mode == "state" ? 300 : 500;
    c.train.optimizer.schedule.kind = nn::LrScheduleKind::kCosine;
    c.train.optimizer.schedule.total_steps = c.train.steps;
    c.encoder.image.random_shift_pad = 0;  // memorizing exact images
    const DemoDataset data(path, BcPolicy::DatasetOptions(c, mode));
    auto policy = MakePolicy(c, mode, data);
    policy->set_normalizers(data.FitObsNormalizers(nn::Normalizer::Kind::kMeanStd));
    const double before = EvaluateLoss(data, data.train_samples(), 64, policy.get());
    TrainOptions run;
    run.progress = false;
    const TrainSummary s = policy->Train(data, run);
    const double after = EvaluateLoss(data, data.train_samples(), 64, policy.get());
    EXPECT_LT(after, before / 100) << mode << ": loss " << before << " -> " << after;
    EXPECT_LT(s.final_train_loss, s.first_loss / 100) << mode;
  }
}

TEST_F(BcTest, SaveLoadGivesIdenticalActionsInEveryMode) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path);
  for (const std::string mode : {"state", "rgb", "pointcloud"}) {
    BcConfig c = SmallConfig();
    c.train.steps = 20;
    const DemoDataset data(path, BcPolicy::DatasetOptions(c, mode));
    auto policy = MakePolicy(c, mode, data);
    TrainOptions run;
    run.progress = false;
    policy->Train(data, run);
    const std::string dir = Path("ckpt_" + mode);
    policy->Save(dir);
    const std::unique_ptr<BcPolicy> loaded = LoadAs<BcPolicy>(dir);
    EXPECT_EQ(loaded->observation_mode(), mode);
    EXPECT_EQ(loaded->action_dim(), 3);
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

TEST_F(BcTest, ActExecutesTheChunkRecedingHorizon) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path);
  const BcConfig c = SmallConfig();  // horizon 4, n_action_steps 2
  const DemoDataset data(path, BcPolicy::DatasetOptions(c, "state"));
  auto policy = MakePolicy(c, "state", data);
  const std::vector<Observation> obs = EpisodeObservations(path, 0);
  // The first prediction's window repeats o_0; its chunk's first two actions are executed.
  ObsBatch window;
  window.Resize(data.dims(), 1, 2);
  SetObsFrame(obs[0], data.dims(), 0, 0, &window);
  SetObsFrame(obs[0], data.dims(), 0, 1, &window);
  const Eigen::MatrixXf chunk0 = policy->Predict(window);
  policy->Reset(0);
  EXPECT_EQ(policy->Act(obs[0]), chunk0.block(0, 0, 3, 1).cwiseMax(-1.0f).cwiseMin(1.0f));
  EXPECT_EQ(policy->Act(obs[1]), chunk0.block(3, 0, 3, 1).cwiseMax(-1.0f).cwiseMin(1.0f));
  // Step 2 predicts again from (o_1, o_2).
  SetObsFrame(obs[1], data.dims(), 0, 0, &window);
  SetObsFrame(obs[2], data.dims(), 0, 1, &window);
  const Eigen::MatrixXf chunk2 = policy->Predict(window);
  EXPECT_EQ(policy->Act(obs[2]), chunk2.block(0, 0, 3, 1).cwiseMax(-1.0f).cwiseMin(1.0f));
}

TEST_F(BcTest, TrainingIsDeterministicForASeed) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path);
  auto train = [&](uint64_t seed, const std::string& dir) {
    BcConfig c = SmallConfig();
    c.train.steps = 30;
    c.train.seed = seed;
    c.train.val_fraction = 0.25;
    c.train.val_every = 10;
    c.train.log_every = 10;
    c.train.use_ema = true;
    const DemoDataset data(path, BcPolicy::DatasetOptions(c, "rgb"));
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

TEST_F(BcTest, TrainerWritesConfigLogAndCheckpointWithTrainingState) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.episodes = 5});
  const std::string out = Path("run");
  TrainRequest request;
  request.obs_mode = "state";
  request.demos_path = path;
  request.out_dir = out;
  request.task_name = "toy_task";
  request.task_config_yaml = "name: toy_task\n";
  request.steps = 40;
  request.progress = false;
  request.config_path = Path("bc.yaml");
  {
    BcConfig c = SmallConfig();
    c.train.val_fraction = 0.2;
    c.train.val_every = 20;
    c.train.log_every = 10;
    c.train.use_ema = true;
    c.train.optimizer.schedule = {nn::LrScheduleKind::kCosine, 5, 1000, 0.0};
    std::ofstream(request.config_path) << ToYaml(c);
  }
  TrainSummary summary;
  const std::unique_ptr<BcPolicy> policy = TrainAs<BcPolicy>(request, &summary);
  EXPECT_EQ(summary.steps, 40);
  EXPECT_TRUE(std::isfinite(summary.final_val_loss));
  // The --steps override rescales the cosine schedule.
  EXPECT_EQ(policy->config().train.optimizer.schedule.total_steps, 40);
  // config.yaml: the resolved run config, loadable back into BcConfig.
  const YAML::Node run = YAML::LoadFile(out + "/config.yaml");
  EXPECT_EQ(run["policy"].as<std::string>(), "bc");
  EXPECT_EQ(run["obs"].as<std::string>(), "state");
  EXPECT_EQ(run["task"].as<std::string>(), "toy_task");
  const BcConfig back = LoadYamlNode<BcConfig>(run["config"], out + "/config.yaml", "config");
  EXPECT_EQ(back.train.steps, 40);
  EXPECT_EQ(ReadFile(out + "/task.yaml"), "name: toy_task\n");
  // train_log.jsonl: steps 10, 20, 30, 40; val_loss at 20 and 40.
  const std::vector<Json> log = ReadJsonLines(out + "/train_log.jsonl");
  ASSERT_EQ(log.size(), 4u);
  EXPECT_EQ(log[0].at("step").get<int64_t>(), 10);
  EXPECT_FALSE(log[0].contains("val_loss"));
  EXPECT_TRUE(log[1].contains("val_loss"));
  EXPECT_TRUE(log[3].contains("val_loss"));
  EXPECT_DOUBLE_EQ(log[3].at("val_loss").get<double>(), summary.final_val_loss);
  EXPECT_GT(log[0].at("lr").get<double>(), 0.0);
  EXPECT_GT(log[0].at("grad_norm").get<double>(), 0.0);
  // The checkpoint: metadata, networks, training state; the loaded policy equals the trained one (EMA).
  const CheckpointReader r(CheckpointPath(out));
  const PolicyMetadata m = ReadPolicyMetadata(r);
  EXPECT_EQ(m.policy_kind, "bc");
  EXPECT_EQ(m.task_name, "toy_task");
  EXPECT_EQ(m.train_seeds, (std::vector<uint64_t>{500, 501, 502, 503, 504}));
  EXPECT_EQ(r.GetMetadata("train_step"), "40");
  EXPECT_THAT(r.ListNetworks(), ::testing::UnorderedElementsAre("encoder", "head", "train_weights"));
  nn::Adam<float> adam(policy->GetParameters().size(), policy->config().train.optimizer);
  r.ReadAdam("train", policy->parameter_tensors(), &adam);
  EXPECT_EQ(adam.step(), 40);
  EXPECT_EQ(LoadAs<BcPolicy>(out)->GetParameters(), policy->GetParameters());
}

TEST_F(BcTest, ErrorsNameTheProblem) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.rgb = false});
  TrainRequest request;
  request.obs_mode = "state";
  request.demos_path = path;
  request.task_name = "lift_cube";
  request.steps = 1;
  request.progress = false;
  request.config_path = Path("bc.yaml");
  std::ofstream(request.config_path) << ToYaml(SmallConfig());
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<BcPolicy>(request); }),
              HasSubstr("holds demonstrations of task 'toy_task', not 'lift_cube'"));
  request.task_name = "toy_task";
  request.obs_mode = "rgb";
  EXPECT_THAT(ErrorOf<DataError>([&] { TrainAs<BcPolicy>(request); }), HasSubstr("needs an rgb_<camera> key"));
  std::ofstream(request.config_path) << "n_obs: 2\nhorizon: 4\nn_action_steps: 8\n";
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<BcPolicy>(request); }),
              HasSubstr("n_action_steps (8) must not exceed horizon (4)"));
  std::ofstream(request.config_path)
      << "train: {steps: 5000, optimizer: {schedule: {kind: cosine, total_steps: 3000}}}\n";
  EXPECT_THAT(
      ErrorOf<ConfigError>([&] { TrainAs<BcPolicy>(request); }),
      HasSubstr("optimizer.schedule.total_steps (3000) < steps (5000): the cosine schedule would reach"));
  std::ofstream(request.config_path) << "head: {widths: [3]}\n";
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<BcPolicy>(request); }), HasSubstr("unknown key 'widths' in bc.head"));
  EXPECT_THAT(ErrorOf<DataError>([&] { LoadAs<BcPolicy>(Path("nowhere")); }), HasSubstr("checkpoint.h5"));
}

TEST(BcConfig, ShippedDefaultLoads) {
  const BcConfig c = LoadYamlFile<BcConfig>(Policies().DefaultConfigPath("bc"), "bc");
  EXPECT_EQ(c.encoder.kind, EncoderKind::kAuto);
  EXPECT_EQ(c.horizon, 16);
  EXPECT_EQ(c.train.optimizer.schedule.total_steps, c.train.steps);
}

}  // namespace
}  // namespace difftop
