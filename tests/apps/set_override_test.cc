// `--set <scope>.<path>=<value>` on the commands (config, train, demos, bench) and `difftop config` for
// task variants and policy configs: the overrides reach the config before it is checked, bad ones are
// errors at the flag, and what a command writes beside its results is the overridden config with the
// --set values listed.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "apps/cli.h"
#include "apps/commands.h"
#include "apps/suite.h"
#include "tests/baselines/baselines_testing.h"
#include "core/demo_file.h"
#include "core/paths.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
using ::testing::StartsWith;
using testing::ScratchDirTest;
using testing::ToyDemoOptions;
using testing::WriteToyDemos;

int Run(const std::string& name, const std::vector<std::string>& args) {
  for (const Command& c : Commands()) {
    if (c.spec.name == name) return c.run(ParseArgs(c.spec, args));
  }
  ADD_FAILURE() << "no command " << name;
  return -1;
}

std::string Output(const std::string& name, const std::vector<std::string>& args) {
  ::testing::internal::CaptureStdout();
  try {
    Run(name, args);
  } catch (...) {
    ::testing::internal::GetCapturedStdout();
    throw;
  }
  return ::testing::internal::GetCapturedStdout();
}

std::string ErrorOf(const std::string& name, const std::vector<std::string>& args) {
  try {
    Output(name, args);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(SetOption, IsRepeatableAndKeepsTheOrder) {
  CommandSpec spec;
  spec.name = "x";
  spec.options = {SetOption("task.*")};
  const ParsedArgs a = ParseArgs(spec, {"--set", "task.a=1", "--set=task.b=[1, 2]", "--set", "task.a=3"});
  EXPECT_EQ(a.GetAll("set"), (std::vector<std::string>{"task.a=1", "task.b=[1, 2]", "task.a=3"}));
  EXPECT_THAT(CommandHelp(spec), HasSubstr("(repeatable)"));
  EXPECT_TRUE(ParseArgs(spec, {}).GetAll("set").empty());
}

TEST(ConfigCommand, PrintsTheMergedVariantWithItsBaseAndTheOverrides) {
  const std::string out =
      Output("config", {"--task", "open_drawer_stiff", "--set", "task.horizon_steps=40", "--set",
                        "task.objects.drawer.joint.friction_n=9.5"});
  EXPECT_THAT(out, StartsWith("# resolved from " + RepoRoot() + "/tasks/configs/open_drawer_stiff.yaml\n# base: " +
                              RepoRoot() + "/tasks/configs/open_drawer.yaml\n# --set task.horizon_steps=40\n"));
  EXPECT_THAT(out, HasSubstr("\nname: open_drawer_stiff\nclass: open_drawer\n"));
  EXPECT_THAT(out, HasSubstr("\nhorizon_steps: 40\n"));
  EXPECT_THAT(out, HasSubstr("friction_n: 9.5"));
  EXPECT_THAT(out, HasSubstr("- name: table"));
}

TEST(ConfigCommand, PrintsAPolicyConfigWithOverrides) {
  const std::string out = Output("config", {"--policy", "bc", "--set", "policy.train.batch_size=8"});
  EXPECT_THAT(out, StartsWith("# bc policy config resolved from " + RepoRoot() + "/baselines/configs/bc.yaml\n"
                              "# --set policy.train.batch_size=8\n"));
  EXPECT_THAT(out, HasSubstr("batch_size: 8"));
  EXPECT_THAT(Output("config", {"--policy", "bc"}), HasSubstr("batch_size: 64"));
}

TEST(ConfigCommand, BadSetValuesAreErrorsAtTheFlag) {
  EXPECT_THAT(ErrorOf("config", {"--policy", "bc", "--set", "policy.train.batchsize=8"}),
              StartsWith("--set policy.train.batchsize=8: unknown key 'batchsize' in bc.train (valid: "));
  EXPECT_EQ(ErrorOf("config", {"--policy", "bc", "--set", "policy.train.batch_size=many"}),
            "--set policy.train.batch_size=many: 'batch_size' in bc.train: expected an integer, found 'many'");
  EXPECT_EQ(ErrorOf("config", {"--task", "open_drawer", "--set", "policy.train.steps=1"}),
            "--set policy.train.steps=1: 'policy' is not a config this command takes: start the path with task "
            "(e.g. task.<key>=<value>)");
  EXPECT_EQ(ErrorOf("config", {"--task", "open_drawer", "--set", "task.objects.drawr.mass_kg=1"}),
            "--set task.objects.drawr.mass_kg=1: no object named 'drawr' (objects: table, cabinet, drawer)");
  EXPECT_THAT(ErrorOf("config", {"--task", "open_drawer", "--policy", "bc"}), HasSubstr("exactly one of"));
}

class SetWritten : public ScratchDirTest {};

TEST_F(SetWritten, TrainWritesTheOverriddenTaskAndPolicyConfigsAndListsTheSetValues) {
  ToyDemoOptions toy;
  toy.task = "lift_cube";
  toy.rgb = false;
  toy.points = false;
  toy.action_dim = 5;  // lift_cube's actions (x, y, z, yaw, gripper): train checks the demos fit the task
  WriteToyDemos(Path("toy.h5"), toy);
  const std::vector<std::string> sets = {"task.horizon_steps=40", "policy.horizon=4", "policy.n_action_steps=2",
                                         "policy.head.hidden_dims=[16]", "policy.train.batch_size=8"};
  std::vector<std::string> args = {"--task", "lift_cube", "--policy", "bc", "--obs", "state", "--demos",
                                   Path("toy.h5"), "--out", Path("run"), "--steps", "2", "--quiet"};
  for (const std::string& s : sets) {
    args.push_back("--set");
    args.push_back(s);
  }
  Output("train", args);
  const std::string task_yaml = ReadFile(Path("run/task.yaml"));
  EXPECT_THAT(task_yaml, StartsWith("# --set task.horizon_steps=40\n"));
  EXPECT_EQ(LoadTaskConfigFromString(task_yaml, "task.yaml").horizon_steps, 40);
  const YAML::Node config = YAML::LoadFile(Path("run/config.yaml"));
  ASSERT_TRUE(config["set"]);
  ASSERT_EQ(config["set"].size(), sets.size());
  for (std::size_t i = 0; i < sets.size(); ++i) EXPECT_EQ(config["set"][i].as<std::string>(), sets[i]);
  EXPECT_EQ(config["config"]["train"]["batch_size"].as<int>(), 8);
  EXPECT_EQ(config["config"]["horizon"].as<int>(), 4);
  EXPECT_EQ(config["config"]["head"]["hidden_dims"][0].as<int>(), 16);
  // The checkpoint's task config is the overridden one too (eval rebuilds the env from it).
  EXPECT_THAT(ErrorOf("train", {"--task", "lift_cube", "--policy", "bc", "--obs", "state", "--demos",
                                Path("toy.h5"), "--out", Path("run2"), "--set", "policy.head.width=3"}),
              StartsWith("--set policy.head.width=3: unknown key 'width' in bc.head"));
}

TEST_F(SetWritten, DemosStoreTheOverriddenTaskConfigInEnvMeta) {
  Output("demos", {"--task", "lift_cube", "--episodes", "1", "--keep-failed", "--out", Path("d.h5"), "--set",
                   "task.horizon_steps=12"});
  const DemoFileInfo info = ReadDemoFileInfo(Path("d.h5"));
  EXPECT_THAT(info.env_meta, StartsWith("# --set task.horizon_steps=12\n"));
  EXPECT_EQ(LoadTaskConfigFromString(info.env_meta, "env_meta").horizon_steps, 12);
  EXPECT_LE(info.episodes.at(0).num_samples, 13);
}

const char kSuite[] = R"(name: t
tasks:
  - {task: open_drawer_stiff, observations: [state]}
policies:
  - {name: bc}
)";

TEST(BenchSet, AppliesToEveryCellAndChangesTheFingerprints) {
  SuiteConfig suite = LoadSuiteConfigFromString(kSuite, RepoRoot() + "/tests/data/suites/inline.yaml");
  const SuitePlan plain = PlanSuite(suite);
  suite.set = {"task.horizon_steps=30", "policy.train.batch_size=16"};
  const SuitePlan plan = PlanSuite(suite);
  ASSERT_EQ(plan.tasks.size(), 1u);
  EXPECT_EQ(plan.tasks[0].horizon_steps, 30);
  ASSERT_EQ(plan.cells.size(), plain.cells.size());
  for (std::size_t i = 0; i < plan.cells.size(); ++i) {
    EXPECT_EQ(plan.cells[i].set, suite.set);
    EXPECT_NE(plan.cells[i].fingerprint, plain.cells[i].fingerprint);
  }
  EXPECT_EQ(plan.demos[0].set, std::vector<std::string>{"task.horizon_steps=30"});
  EXPECT_NE(plan.demos[0].file, plain.demos[0].file);
  EXPECT_THAT(ToYaml(plan.suite), HasSubstr("set: [task.horizon_steps=30, policy.train.batch_size=16]"));
  // A policy.* override that does not fit an entry's config fails the plan, naming the flag and the entry.
  suite.set = {"policy.train.batchsize=16"};
  try {
    PlanSuite(suite);
    ADD_FAILURE() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), StartsWith("--set policy.train.batchsize=16: policies[0] (bc, "));
    EXPECT_THAT(e.what(), HasSubstr("unknown key 'batchsize' in bc.train"));
  }
  suite.set = {"task.objects.drawr.mass_kg=1"};
  try {
    PlanSuite(suite);
    ADD_FAILURE() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), "--set task.objects.drawr.mass_kg=1: tasks[0] (open_drawer_stiff): no object "
                                     "named 'drawr' (objects: table, cabinet, drawer)");
  }
}

}  // namespace
}  // namespace difftop
