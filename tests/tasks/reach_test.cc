// reach: the dense reward is 1 - tanh(5 d), bounded in [0, 1], rises along the expert's trajectories and
// is highest at success; the state layout; the targets stay in their range.
#include "tasks/reach.h"

#include <gtest/gtest.h>

#include <cmath>

#include "envs/env.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

TEST(Reach, RewardIsOneMinusTanhOfTheDistanceAndStateHoldsTheTarget) {
  Env env(MakeTask(LoadTaskConfig("reach")), EnvOptions{});
  const Observation obs = env.Reset(3);
  const Reach& task = dynamic_cast<const Reach&>(env.task());
  const Eigen::Vector3d tcp = env.scene().robot().X_WG().translation();
  const double d = (task.target() - tcp).norm();
  EXPECT_NEAR(task.Distance(env.scene()), d, 1e-12);
  EXPECT_NEAR(task.Reward(env.scene()), 1.0 - std::tanh(5.0 * d), 1e-12);
  EXPECT_NEAR(task.Metrics(env.scene()).at("distance_m"), d, 1e-12);
  ASSERT_EQ(obs.state.size(), 6);
  EXPECT_TRUE(obs.state.head<3>().isApprox(task.target().cast<float>()));
  EXPECT_TRUE(obs.state.tail<3>().isApprox((task.target() - tcp).cast<float>(), 1e-5f));
  EXPECT_EQ(env.action_dim(), 3);
}

TEST(Reach, RewardRisesAlongTheExpertAndIsHighestAtSuccess) {
  Env env(MakeTask(LoadTaskConfig("reach")), EnvOptions{});
  double first_sum = 0.0, last_sum = 0.0;
  for (uint64_t seed = 0; seed < 10; ++seed) {
    env.Reset(seed);
    std::unique_ptr<Expert> expert = env.task().MakeExpert();
    Rng rng(seed);
    expert->Reset(&rng);
    std::vector<double> rewards;
    bool succeeded = false;
    for (int t = 0; t < env.horizon_steps(); ++t) {
      const StepResult r = env.Step(expert->Act(env.scene()));
      EXPECT_GE(r.reward, 0.0);
      EXPECT_LE(r.reward, 1.0);
      if (r.info.success) EXPECT_GT(r.reward, 1.0 - std::tanh(5.0 * 0.02) - 1e-9);
      succeeded = succeeded || r.info.success;
      rewards.push_back(r.reward);
      if (r.done) break;
    }
    EXPECT_TRUE(succeeded) << "seed " << seed;
    first_sum += rewards.front();
    last_sum += rewards.back();
  }
  EXPECT_GT(last_sum, first_sum + 1.0);  // on average the reward rises from the first step to the last
}

TEST(Reach, TargetsStayInTheirRange) {
  const TaskConfig config = LoadTaskConfig("reach");
  Env env(MakeTask(config), EnvOptions{});
  const RangeConfig& range = config.randomization.at("target_xyz_m");
  for (uint64_t seed = 0; seed < 20; ++seed) {
    env.Reset(seed);
    const Eigen::Vector3d p = dynamic_cast<const Reach&>(env.task()).target();
    for (int i = 0; i < 3; ++i) {
      EXPECT_GE(p(i), range.low[i]);
      EXPECT_LE(p(i), range.high[i]);
    }
  }
}

}  // namespace
}  // namespace difftop
