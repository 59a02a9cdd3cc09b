// --threads changes how fast a cell runs, never what it computes: every registered policy, trained with
// its shipped default config for a few steps, ends with bit-identical weights on 1 and 2 compute threads
// (core/parallel.h), and the command-line flag is checked.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "apps/policies.h"
#include "core/errors.h"
#include "core/parallel.h"
#include "tests/apps/main_testing.h"
#include "tests/baselines/baselines_testing.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;

class ThreadsTest : public testing::ScratchDirTest, public ::testing::WithParamInterface<std::string> {
 protected:
  void TearDown() override {
    SetComputeThreads(1);
    testing::ScratchDirTest::TearDown();
  }

  // Trains `kind` for 3 steps on `threads` threads (with the toy BC base when it needs one) and
  // returns its inference weights.
  nn::Vector<float> TrainedWeights(const std::string& kind, int threads, const std::string& obs) {
    SetComputeThreads(threads);
    TrainRequest request;
    request.obs_mode = obs;
    request.demos_path = Path("demos.h5");
    request.out_dir = Path(kind + "_" + obs + "_t" + std::to_string(threads));
    request.task_name = "toy_task";
    request.task_config_yaml = "name: toy_task\n";
    request.steps = 3;
    request.progress = false;
    TrainedPolicy trained;
    try {
      trained = Policies().Train(kind, request);
    } catch (const ConfigError& e) {
      if (std::string(e.what()).find("base") == std::string::npos) throw;
      request.base_dir = Path("base");
      trained = Policies().Train(kind, request);
    }
    return trained.policy->GetParameters();
  }

  void WriteDemosAndBase() {
    testing::WriteToyDemos(Path("demos.h5"));
    SetComputeThreads(1);
    testing::TrainToyBc(Path("demos.h5"), Path("base"), 5, /*horizon=*/16, /*n_action_steps=*/8);
  }
};

TEST_P(ThreadsTest, TrainingIsBitIdenticalOnOneAndTwoThreads) {
  WriteDemosAndBase();
  const nn::Vector<float> one = TrainedWeights(GetParam(), 1, "state");
  const nn::Vector<float> two = TrainedWeights(GetParam(), 2, "state");
  ASSERT_EQ(one.size(), two.size());
  EXPECT_TRUE(one == two) << GetParam() << ": weights differ between 1 and 2 threads";
}

INSTANTIATE_TEST_SUITE_P(EveryPolicy, ThreadsTest, ::testing::ValuesIn(Policies().names()),
                         [](const auto& info) { return info.param; });

// The encoders of the image and point-cloud modes, through BC (the other policies share them).
class ThreadsEncoderTest : public ThreadsTest {};
TEST_P(ThreadsEncoderTest, BcTrainingIsBitIdenticalOnOneAndTwoThreads) {
  WriteDemosAndBase();
  const nn::Vector<float> one = TrainedWeights("bc", 1, GetParam());
  const nn::Vector<float> two = TrainedWeights("bc", 2, GetParam());
  EXPECT_TRUE(one == two) << GetParam();
}
INSTANTIATE_TEST_SUITE_P(ImageAndPoints, ThreadsEncoderTest, ::testing::Values("rgb", "pointcloud"));

TEST(ThreadsFlagTest, OutOfRangeValuesAreRefusedAtTheFlag) {
  SetComputeThreads(1);  // earlier tests of this process may have run commands that set it
  for (const char* command : {"train", "eval", "bench"}) {
    for (const char* bad : {"0", "65"}) {
      std::vector<std::string> args = {command, "--threads", bad};
      if (std::string(command) == "train") {
        args.insert(args.end(), {"--task", "lift_cube", "--policy", "bc", "--obs", "state", "--demos",
                                 "/nonexistent.h5", "--out", "/tmp/difftop_threads_test_out"});
      } else if (std::string(command) == "eval") {
        args.insert(args.end(), {"--checkpoint", "/nonexistent"});
      } else {
        args.insert(args.end(), {"--out", "/tmp/difftop_threads_test_out"});
      }
      std::string err;
      EXPECT_EQ(testing::RunMain(args, &err), 2) << command << " " << bad;
      EXPECT_THAT(err, HasSubstr("--threads: must be in [1, 64]")) << command << " " << bad << ": " << err;
    }
  }
  EXPECT_EQ(ComputeThreads(), 1);  // a refused value changes nothing
}

}  // namespace
}  // namespace difftop
