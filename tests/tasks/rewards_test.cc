// Dense rewards (docs/rewards.md), for every registered task: bounded in [0, 1], exactly 1 whenever the
// task succeeds, and rising along the scripted expert's trajectories; and the config's `reward: dense |
// sparse` choice.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "core/errors.h"
#include "core/yaml_io.h"
#include "envs/env.h"
#include "tasks/registry.h"
#include "tests/tasks/task_config_testing.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;

// Rewards and success flags of one expert episode (ended 3 steps after success, as the contract's).
struct Rollout {
  std::vector<double> rewards;
  std::vector<bool> success;
};

Rollout ExpertRollout(const TaskConfig& config, uint64_t seed) {
  EnvOptions options;
  options.stop_after_success_steps = 3;
  Env env(MakeTask(config), options);
  env.Reset(seed);
  std::unique_ptr<Expert> expert = env.task().MakeExpert();
  Rng rng(EpisodeSeed(config.name, "expert", seed));
  expert->Reset(&rng);
  Rollout r;
  while (true) {
    const StepResult step = env.Step(expert->Act(env.scene()));
    r.rewards.push_back(step.reward);
    r.success.push_back(step.info.success);
    if (step.done) break;
  }
  return r;
}

double Mean(const std::vector<double>& v, std::size_t begin, std::size_t end) {
  return std::accumulate(v.begin() + begin, v.begin() + end, 0.0) / static_cast<double>(end - begin);
}

class DenseReward : public ::testing::TestWithParam<std::string> {};

// cartpole_swingup's dense reward is DMC's own (comparable with published returns): 1 only when the
// pole is upright, centred, still and unforced, so a success step (within 0.1 rad, 25 cm) earns a
// little less. reach's is 1 - tanh(5 d), TD-MPC's shaping of a reaching task: 1 only at d = 0, at
// least 1 - tanh(5 * 0.02) = 0.90 inside the 2 cm of success. Every other task's dense reward is exactly
// 1 on success.
double SuccessReward(const std::string& task) {
  if (task == "cartpole_swingup") return 0.9;
  if (task == "reach") return 1.0 - std::tanh(5.0 * 0.02);
  return 1.0;
}

TEST_P(DenseReward, IsBoundedIsOneOnSuccessAndRisesAlongTheExpertsTrajectories) {
  const TaskConfig config = LoadTaskConfig(GetParam());
  ASSERT_EQ(config.reward_kind(), "dense");
  double first = 0.0, last = 0.0;
  const int seeds = 3;
  for (int i = 0; i < seeds; ++i) {
    const uint64_t seed = config.demos.seed_start + i;
    const Rollout r = ExpertRollout(config, seed);
    ASSERT_GE(r.rewards.size(), 4u);
    bool succeeded = false;
    for (std::size_t t = 0; t < r.rewards.size(); ++t) {
      EXPECT_GE(r.rewards[t], 0.0) << "seed " << seed << " step " << t;
      EXPECT_LE(r.rewards[t], 1.0) << "seed " << seed << " step " << t;
      if (r.success[t] && SuccessReward(GetParam()) == 1.0) {
        EXPECT_EQ(r.rewards[t], 1.0) << "a success step's reward: seed " << seed << " step " << t;
      } else if (r.success[t]) {
        EXPECT_GE(r.rewards[t], SuccessReward(GetParam())) << "a success step's reward: seed " << seed << " step " << t;
      }
      succeeded = succeeded || r.success[t];
    }
    EXPECT_TRUE(succeeded) << "seed " << seed;
    const std::size_t q = r.rewards.size() / 4;
    first += Mean(r.rewards, 0, q) / seeds;
    last += Mean(r.rewards, r.rewards.size() - q, r.rewards.size()) / seeds;
  }
  EXPECT_GT(last, first) << GetParam() << ": mean reward of the first quarter " << first << ", of the last " << last;
}

TEST_P(DenseReward, SparseChoiceIsTheSuccessIndicator) {
  const TaskConfig config = LoadTaskConfig(GetParam(), {"task.reward=sparse"});
  ASSERT_EQ(config.reward_kind(), "sparse");
  const Rollout r = ExpertRollout(config, config.demos.seed_start);
  for (std::size_t t = 0; t < r.rewards.size(); ++t) {
    EXPECT_EQ(r.rewards[t], r.success[t] ? 1.0 : 0.0) << "step " << t;
  }
  EXPECT_EQ(r.rewards.back(), 1.0);
}

INSTANTIATE_TEST_SUITE_P(AllTasks, DenseReward, ::testing::ValuesIn(RegisteredTaskNames()),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });

// The manipulation tasks' dense rewards are staged: before the expert touches anything the reward is
// below the grasp stage, so an agent is paid for progress it has not made yet only through `reach`.
TEST(DenseRewardStages, StartBelowTheGraspStage) {
  for (const std::string task : {"lift_cube", "stack_cube", "open_drawer", "peg_insertion"}) {
    const TaskConfig config = LoadTaskConfig(task);
    Env env(MakeTask(config), EnvOptions{});
    env.Reset(config.demos.seed_start);
    const StepResult r = env.Step(Eigen::VectorXf::Zero(env.action_dim()));
    EXPECT_GT(r.reward, 0.0) << task;
    EXPECT_LT(r.reward, 0.25) << task << ": reach alone is worth at most 0.25";
  }
}

// ... and the expert's trajectory passes through the grasp stage: some step before success is paid for
// a grasp (reach + grasp weights, 0.4 or 0.5, and more), so Grasped() sees the fingers on the object.
TEST(DenseRewardStages, TheExpertReachesTheGraspStageBeforeSuccess) {
  for (const std::string task : {"lift_cube", "stack_cube", "open_drawer", "peg_insertion"}) {
    const TaskConfig config = LoadTaskConfig(task);
    const Rollout r = ExpertRollout(config, config.demos.seed_start);
    double best = 0.0;
    for (std::size_t t = 0; t < r.rewards.size(); ++t) {
      if (!r.success[t]) best = std::max(best, r.rewards[t]);
    }
    EXPECT_GT(best, 0.45) << task << ": the best reward before success";
    EXPECT_LT(best, 1.0) << task;
  }
}

TEST(RewardConfig, AbsentKeyIsDenseAndIsNotWrittenSoOldConfigsResolveToTheSameText) {
  for (const std::string& task : RegisteredTaskNames()) {
    const TaskConfig config = LoadTaskConfig(task);
    EXPECT_FALSE(config.reward.has_value()) << task;
    EXPECT_EQ(ToYaml(config).find("\nreward:"), std::string::npos) << task;
  }
  const TaskConfig sparse = LoadTaskConfig("lift_cube", {"task.reward=sparse"});
  const std::string yaml = ToYaml(sparse);
  EXPECT_THAT(yaml, HasSubstr("\nreward: sparse\n"));
  EXPECT_EQ(LoadTaskConfigFromString(yaml, "resolved.yaml").reward_kind(), "sparse");
}

// robot.position_actions likewise: absent means delta and is not written, so every shipped task resolves
// to the text it had before the key existed (the benchmark runner's demos and cell fingerprints hash it).
TEST(PositionActionsConfig, AbsentKeyIsDeltaAndIsNotWrittenSoOldConfigsResolveToTheSameText) {
  for (const std::string& task : RegisteredTaskNames()) {
    const TaskConfig config = LoadTaskConfig(task);
    EXPECT_FALSE(config.robot.position_actions.has_value()) << task;
    EXPECT_FALSE(config.robot.absolute_positions()) << task;
    EXPECT_EQ(ToYaml(config).find("position_actions"), std::string::npos) << task;
  }
  const TaskConfig absolute = LoadTaskConfig("push_t", {"task.robot.position_actions=absolute"});
  const std::string yaml = ToYaml(absolute);
  EXPECT_THAT(yaml, HasSubstr("position_actions: absolute\n"));
  EXPECT_TRUE(LoadTaskConfigFromString(yaml, "resolved.yaml").robot.absolute_positions());
}

TEST(RewardConfig, UnknownKindIsALocatedError) {
  const std::string yaml = testing::EditedTaskYaml("lift_cube", "horizon_steps: 60", "horizon_steps: 60\nreward: shaped");
  EXPECT_THAT(testing::TaskConfigErrorOf(yaml), HasSubstr("bad.yaml:5:"));
  EXPECT_THAT(testing::TaskConfigErrorOf(yaml), HasSubstr("shaped"));
  EXPECT_THAT(testing::TaskConfigErrorOf(yaml), HasSubstr("dense"));
}

TEST(PositionActionsConfig, UnknownModeAndAbsoluteWithoutARobotAreLocatedErrors) {
  const std::string unknown = testing::EditedTaskYaml("push_t", "  actions: [x, y]\n",
                                                      "  actions: [x, y]\n  position_actions: relative\n");
  EXPECT_THAT(testing::TaskConfigErrorOf(unknown), HasSubstr("bad.yaml:"));
  EXPECT_THAT(testing::TaskConfigErrorOf(unknown), HasSubstr("relative"));
  EXPECT_THAT(testing::TaskConfigErrorOf(unknown), HasSubstr("absolute"));
  const std::string no_robot = testing::EditedTaskYaml("cartpole_swingup", "  actions: [force]\n",
                                                       "  actions: [force]\n  position_actions: absolute\n");
  EXPECT_THAT(testing::TaskConfigErrorOf(no_robot), HasSubstr("position_actions: absolute needs a robot"));
}

}  // namespace
}  // namespace difftop
