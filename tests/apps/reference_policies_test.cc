// apps/reference_policies.h: noop acts with zeros; expert, acting through its replica of the evaluated
// environment, reproduces the scripted expert of `difftop demos` episode for episode on the test seeds.
#include "apps/reference_policies.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "apps/evaluate.h"
#include "envs/env.h"
#include "tasks/demos.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;

TEST(ReferencePolicies, NoopActsWithZeros) {
  const TaskConfig task = LoadTaskConfig("lift_cube");
  const std::unique_ptr<Policy> noop = MakeReferencePolicy("noop", task, "rgb");
  EXPECT_EQ(noop->kind(), "noop");
  EXPECT_EQ(noop->observation_mode(), "rgb");
  noop->Reset(3);
  EXPECT_EQ(noop->Act(Observation{}), Eigen::VectorXf::Zero(task.robot.action_dim()));
  EXPECT_THROW(noop->Save("/nonexistent"), std::logic_error);
  EXPECT_THROW(MakeReferencePolicy("bc", task, "state"), std::invalid_argument);
  EXPECT_TRUE(IsReferenceKind("expert"));
  EXPECT_FALSE(IsReferenceKind("bc"));
}

TEST(ReferencePolicies, ExpertReproducesTheRecordedExpertOnTheTestSeeds) {
  const TaskConfig task = LoadTaskConfig("lift_cube");
  const std::vector<uint64_t> seeds = EvalSeeds(task, EvalSplit::kTest, std::nullopt, 3);
  const std::unique_ptr<Policy> expert = MakeReferencePolicy("expert", task, "state");
  EvalOptions options;
  options.stop_after_success_steps = 5;  // as RecordDemos
  options.progress = false;
  const std::vector<EpisodeRecord> records = Evaluate(expert.get(), task, seeds, options);
  EnvOptions env_options;
  env_options.stop_after_success_steps = 5;
  Env env(MakeTask(task), env_options);
  int successes = 0;
  for (std::size_t i = 0; i < seeds.size(); ++i) {
    const DemoEpisode demo = RunExpertEpisode(&env, seeds[i], {"state"});
    EXPECT_EQ(records[i].success_at_end, demo.success) << seeds[i];
    EXPECT_EQ(records[i].steps, static_cast<int>(demo.actions.size()) / demo.action_dim) << seeds[i];
    EXPECT_EQ(records[i].failure, "") << seeds[i];
    successes += records[i].success_at_end ? 1 : 0;
  }
  EXPECT_GE(successes, 2);  // the lift_cube expert succeeds almost always
  // noop does not lift the cube.
  const std::unique_ptr<Policy> noop = MakeReferencePolicy("noop", task, "state");
  for (const EpisodeRecord& r : Evaluate(noop.get(), task, seeds, options)) EXPECT_FALSE(r.success_once);
}

}  // namespace
}  // namespace difftop
