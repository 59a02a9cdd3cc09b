// The contract every registered task meets (style.md: contract tests over registries): it resets, it
// renders in every observation mode, its scripted expert succeeds at the documented rate, its rollouts
// are bit-identical for a seed, and its demonstrations round-trip through HDF5 and replay exactly.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>

#include "core/demo_file.h"
#include "envs/env.h"
#include "tasks/demos.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

class TaskContract : public ::testing::TestWithParam<std::string> {};

TEST_P(TaskContract, ResetsAndObservesInEveryMode) {
  const TaskConfig config = LoadTaskConfig(GetParam());
  EnvOptions options;
  options.observations = config.observations;
  Env env(MakeTask(config), options);
  const Observation obs = env.Reset(1);
  EXPECT_EQ(obs.proprio.size(), Robot::kProprioDim);
  EXPECT_GT(obs.state.size(), 0);
  EXPECT_TRUE(obs.state.allFinite());
  if (std::count(config.observations.begin(), config.observations.end(), "rgb")) {
    ASSERT_EQ(obs.images.size(), config.cameras.size());
    for (std::size_t i = 0; i < obs.images.size(); ++i) {
      const CameraImage& v = obs.images[i];
      EXPECT_EQ(v.name, config.cameras[i].name);
      EXPECT_EQ(v.rgb.size(), static_cast<std::size_t>(config.cameras[i].width * config.cameras[i].height * 3));
      // The scene is visible: not a single flat colour.
      EXPECT_GT(*std::max_element(v.rgb.begin(), v.rgb.end()) - *std::min_element(v.rgb.begin(), v.rgb.end()), 40);
    }
  }
  if (std::count(config.observations.begin(), config.observations.end(), "pointcloud")) {
    EXPECT_EQ(obs.points.cols(), config.pointcloud.num_points);
    EXPECT_EQ(obs.points.rows(), config.pointcloud.num_rows());
    EXPECT_TRUE(obs.points.allFinite());
  }
}

TEST_P(TaskContract, ExpertSucceedsAtTheDocumentedRate) {
  const TaskConfig config = LoadTaskConfig(GetParam());
  EnvOptions options;
  options.stop_after_success_steps = 3;
  Env env(MakeTask(config), options);
  const int episodes = 30;
  int successes = 0;
  std::vector<uint64_t> failed;
  for (int i = 0; i < episodes; ++i) {
    const DemoEpisode e = RunExpertEpisode(&env, config.demos.seed_start + i, {"state"});
    successes += e.success ? 1 : 0;
    if (!e.success) failed.push_back(e.seed);
  }
  // The bar is 90% of its own reset distribution; README states the rate over 100 seeds.
  EXPECT_GE(successes, 27) << GetParam() << ": expert succeeded on " << successes << "/" << episodes
                           << " seeds; first failures: " << ::testing::PrintToString(failed);
}

TEST_P(TaskContract, SameSeedAndActionsGiveBitIdenticalStatesAndImages) {
  const TaskConfig config = LoadTaskConfig(GetParam());
  auto rollout = [&](std::vector<Eigen::VectorXd>* states, std::vector<std::vector<uint8_t>>* images) {
    EnvOptions options;
    options.observations = {"state", "rgb"};
    Env env(MakeTask(config), options);
    env.Reset(7);
    std::unique_ptr<Expert> expert = env.task().MakeExpert();
    Rng rng(11);
    expert->Reset(&rng);
    for (int t = 0; t < 25; ++t) {
      StepResult r = env.Step(expert->Act(env.scene()));
      states->push_back(env.FlatState());
      images->push_back(r.observation.images.at(0).rgb);
      if (r.done) break;
    }
  };
  std::vector<Eigen::VectorXd> s1, s2;
  std::vector<std::vector<uint8_t>> i1, i2;
  rollout(&s1, &i1);
  rollout(&s2, &i2);
  ASSERT_EQ(s1.size(), s2.size());
  for (std::size_t t = 0; t < s1.size(); ++t) {
    ASSERT_EQ(s1[t].size(), s2[t].size());
    EXPECT_EQ(0, std::memcmp(s1[t].data(), s2[t].data(), sizeof(double) * s1[t].size())) << "state at step " << t;
    EXPECT_EQ(i1[t], i2[t]) << "image at step " << t;
  }
}

TEST_P(TaskContract, DemonstrationsRoundTripAndReplayExactly) {
  const TaskConfig config = LoadTaskConfig(GetParam());
  const std::string path = (std::filesystem::temp_directory_path() / ("contract_" + GetParam() + ".h5")).string();
  RecordOptions options;
  options.episodes = 2;
  options.observations = config.observations;
  options.progress = false;
  options.keep_failed = true;
  const RecordStats stats = RecordDemos(config, options, path);
  EXPECT_EQ(stats.kept, 2);
  const DemoFileInfo info = ReadDemoFileInfo(path);
  EXPECT_EQ(info.task, config.name);
  EXPECT_EQ(info.num_demos, 2);
  EXPECT_EQ(LoadTaskConfigFromString(info.env_meta, "env_meta").name, config.name);
  EXPECT_TRUE(info.datasets.count("obs/agent_pos"));
  EXPECT_TRUE(info.datasets.count("obs/object"));
  for (int k = 0; k < 2; ++k) {
    const ReplayReport r = ReplayDemo(path, k);
    EXPECT_TRUE(r.states_match) << "demo " << k << " first mismatch at step " << r.first_mismatch_step;
    EXPECT_EQ(r.steps, info.episodes[k].num_samples);
    EXPECT_EQ(r.success, info.episodes[k].success);
  }
  std::filesystem::remove(path);
}

INSTANTIATE_TEST_SUITE_P(AllTasks, TaskContract, ::testing::ValuesIn(RegisteredTaskNames()),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });

}  // namespace
}  // namespace difftop
