// Issue 13 items 5 and 6 at the command line (README "Reliability", "Validation"): directories where files
// are expected and files where directories are expected are errors naming the flag (a directory as
// --config used to train 2000 default steps and exit 0; as --task it said "missing key 'name'"); counts
// past their limits fail at the flag (--episodes 1e9 was std::bad_alloc); policy configs have upper
// bounds (train.steps 1e12 ran forever); demonstrations whose actions do not fit the task fail before
// training (7 columns ended in "Robot::SetAction: expected 5 values"); a checkpoint whose task metadata
// does not fit its networks fails before any episode ("SetObsFrame: state has 9 values").
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "apps/commands.h"
#include "apps/data_checks.h"
#include "baselines/bc.h"
#include "core/errors.h"
#include "core/paths.h"
#include "core/yaml_io.h"
#include "tasks/registry.h"
#include "tests/baselines/baselines_testing.h"
#include "tests/apps/main_testing.h"

namespace difftop {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

using testing::RunMain;

class ValidationTest : public testing::ScratchDirTest {
 protected:
  std::string Dir(const std::string& name) {
    fs::create_directories(Path(name));
    return Path(name);
  }
  std::string File(const std::string& name, const std::string& text = "") {
    std::ofstream(Path(name)) << text;
    return Path(name);
  }
};

TEST_F(ValidationTest, ADirectoryWhereAFileIsExpectedNamesTheFlag) {
  const std::string dir = Dir("d");
  std::string err;
  EXPECT_EQ(RunMain({"train", "--task", "lift_cube", "--policy", "bc", "--obs", "state", "--demos",
                     File("demos.h5"), "--out", Path("run"), "--config", dir},
                    &err),
            2);
  EXPECT_EQ(err, "difftop train: --config: '" + dir + "' is a directory, expected a file (<file.yaml>)\n");
  EXPECT_EQ(RunMain({"train", "--task", dir + "/", "--policy", "bc", "--obs", "state", "--demos", dir, "--out",
                     Path("run")},
                    &err),
            2);
  EXPECT_THAT(err, HasSubstr("--task: '" + dir + "/' is a directory, expected a file (<name|file.yaml>)"));
  EXPECT_EQ(RunMain({"train", "--task", "lift_cube", "--policy", "bc", "--obs", "state", "--demos", dir, "--out",
                     Path("run")},
                    &err),
            2);
  EXPECT_THAT(err, HasSubstr("--demos: '" + dir + "' is a directory, expected a file (<file.h5>)"));
  EXPECT_EQ(RunMain({"demos", "--task", "lift_cube", "--out", dir}, &err), 2);
  EXPECT_THAT(err, HasSubstr("--out: '" + dir + "' is a directory, expected a file (<file.h5>)"));
  EXPECT_EQ(RunMain({"inspect", dir}, &err), 2);
  EXPECT_THAT(err, HasSubstr(dir + ": '" + dir + "' is a directory, expected a file (<file.h5>)"));
  EXPECT_FALSE(fs::exists(Path("run")));
}

TEST_F(ValidationTest, AFileWhereADirectoryIsExpectedNamesTheFlag) {
  const std::string file = File("checkpoint.h5", "not a checkpoint");
  std::string err;
  EXPECT_EQ(RunMain({"eval", "--checkpoint", file, "--quiet"}, &err), 2);
  EXPECT_EQ(err, "difftop eval: --checkpoint: '" + file +
                     "' is a file, expected a directory (<dir>): give the directory itself\n");
  EXPECT_EQ(RunMain({"render", "--task", "lift_cube", "--out", file}, &err), 2);
  EXPECT_THAT(err, HasSubstr("--out: '" + file + "' is a file, expected a directory (<dir>)"));
}

TEST_F(ValidationTest, CountsPastTheirLimitsFailAtTheFlag) {
  std::string err;
  EXPECT_EQ(RunMain({"demos", "--task", "lift_cube", "--episodes", "1000000000", "--out", Path("d.h5")}, &err), 2);
  EXPECT_EQ(err, "difftop demos: --episodes: 1000000000 is out of range: expected 1 <= --episodes <= 1000000\n");
  // Past 32 bits (GetInt would wrap 4294967297 to 1).
  EXPECT_EQ(RunMain({"eval", "--checkpoint", Path("none"), "--episodes", "4294967297"}, &err), 2);
  EXPECT_THAT(err, HasSubstr("--episodes: 4294967297 is out of range"));
  EXPECT_EQ(RunMain({"train", "--task", "lift_cube", "--policy", "bc", "--obs", "state", "--demos", Path("d.h5"),
                     "--out", Path("run"), "--steps", "1000000000000"},
                    &err),
            2);
  EXPECT_THAT(err, HasSubstr("--steps: 1000000000000 is out of range: expected 1 <= --steps <= 100000000"));
  EXPECT_FALSE(fs::exists(Path("d.h5")));
}

TEST_F(ValidationTest, PolicyConfigsBoundStepsAndBatch) {
  const auto error = [](const std::string& yaml) {
    return testing::ErrorOf<ConfigError>([&] { LoadYamlString<BcConfig>(yaml, "bc.yaml", "bc"); });
  };
  EXPECT_EQ(error("train:\n  steps: 1000000000000\n"),
            "bc.yaml:2:3: 'steps' in bc.train = 1e+12 is out of range: expected 1.0 <= steps <= 1e+08");
  EXPECT_THAT(error("train: {batch_size: 1000000000}\n"),
              HasSubstr("bc.yaml:1:9: 'batch_size' in bc.train = 1e+09 is out of range: expected 1.0 <= "
                        "batch_size <= 65536.0"));
  EXPECT_THAT(error("head: {hidden_dims: [256, 1000000]}\n"), HasSubstr("hidden_dims <= 8192.0"));
  EXPECT_THAT(error("train: {steps: 10}\ntrain: {steps: 20}\n"), HasSubstr("bc.yaml:2:1: duplicate key 'train'"));
  // The shipped policy configs lie within the bounds.
  EXPECT_NO_THROW(LoadYamlFile<BcConfig>(Policies().DefaultConfigPath("bc"), "bc"));
  for (const std::string& name : Policies().names()) {
    EXPECT_NO_THROW(ParseYamlFile(Policies().DefaultConfigPath(name))) << name;  // no duplicate keys
  }
}

TEST_F(ValidationTest, DemosWithActionsThatDoNotFitTheTaskFailBeforeTraining) {
  const std::string demos = Path("seven.h5");
  testing::ToyDemoOptions toy;
  toy.action_dim = 7;
  toy.rgb = toy.points = false;
  toy.task = "lift_cube";
  testing::WriteToyDemos(demos, toy);
  const std::string expected = demos + ": /data/demo_0/actions: shape (6, 7), but task 'lift_cube' has 5 actions "
                                       "per step (x, y, z, yaw, gripper): the file belongs to another task or was "
                                       "edited; record it with `difftop demos --task lift_cube`";
  EXPECT_EQ(testing::ErrorOf<DataError>([&] { CheckDemosFitTask(demos, LoadTaskConfig("lift_cube")); }), expected);
  std::string err;
  EXPECT_EQ(RunMain({"train", "--task", "lift_cube", "--policy", "bc", "--obs", "state", "--demos", demos, "--out",
                     Path("run"), "--quiet"},
                    &err),
            2);
  EXPECT_EQ(err, "difftop train: " + expected + "\n");
  EXPECT_FALSE(fs::exists(Path("run/checkpoint.h5")));
}

TEST_F(ValidationTest, ACheckpointWhoseTaskDoesNotFitItsNetworksFailsBeforeAnyEpisode) {
  // A toy BC (3 actions, state of 4) whose checkpoint says it is for lift_cube (5 actions, state of 9+).
  const std::string demos = Path("toy.h5");
  testing::ToyDemoOptions toy;
  toy.rgb = toy.points = false;
  testing::WriteToyDemos(demos, toy);
  BcConfig c;
  c.encoder.latent_dim = 8;
  c.encoder.state.hidden_dims = {16};
  c.head.hidden_dims = {16};
  c.horizon = 4;
  c.n_action_steps = 2;
  const DemoDataset data(demos, BcPolicy::DatasetOptions(c, "state"));
  const TaskConfig lift = LoadTaskConfig("lift_cube");
  c.train.steps = 1;
  c.train.val_fraction = 0.0;
  BcPolicy bc(c, MakePolicyMetadata("bc", "", "state", data, "lift_cube", ToYaml(lift)));
  TrainOptions run;
  run.progress = false;
  bc.Train(data, run);
  const std::string dir = Path("ckpt");
  bc.Save(dir);
  std::string err;
  EXPECT_EQ(RunMain({"eval", "--checkpoint", dir, "--quiet"}, &err), 2);
  EXPECT_EQ(err, "difftop eval: " + dir +
                     "/checkpoint.h5: /metadata/action_dim: the networks output 3 actions, task 'lift_cube' takes 5 "
                     "(x, y, z, yaw, gripper): the stored task config does not belong to these networks (a damaged "
                     "or edited checkpoint?); retrain, or evaluate the checkpoint it came from\n");
  EXPECT_FALSE(fs::exists(dir + "/episodes.jsonl"));
  // The state size is compared too (same action count, other state).
  PolicyMetadata m = bc.metadata();
  m.action_dim = 5;
  EXPECT_THAT(testing::ErrorOf<DataError>([&] { CheckCheckpointFitsTask("c.h5", m, lift); }),
              HasSubstr("c.h5: /metadata/obs_dims_yaml: state has "));
  EXPECT_THAT(testing::ErrorOf<DataError>([&] { CheckCheckpointFitsTask("c.h5", m, lift); }),
              HasSubstr("values in task 'lift_cube', but the networks read 4"));
}

}  // namespace
}  // namespace difftop
