// Learning check (ctest label "learning"): BC with privileged state observations learns lift_cube.
//
// Records 100 scripted-expert demonstrations of lift_cube (seeds 0..99, state observations), trains BC
// with the shipped default config (baselines/configs/bc.yaml: 3000 steps, batch 64, seed 0), loads the
// checkpoint and evaluates it on the 50 held-out seeds of the task's eval split (100000..100049) for the
// full 60-step horizon.
//
// Measured (this build, -O3 -march=native, 2-core AMD EPYC): training seeds 0, 1, 2, 3, 4 reached success
// 46, 50, 49, 47, 48 of 50 (0.92 .. 1.00); chance (a policy that does not move) is 0. The test trains with
// seed 0 and asserts at least 40 of 50 (0.80): the measured minimum minus a margin for other compilers and
// instruction sets, still far above chance. About 15 s of CPU time (under a minute on a busy 2-core machine).
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "apps/evaluate.h"
#include "apps/policies.h"
#include "tasks/demos.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

TEST(BcLearning, StateBcLiftsTheCubeOnHeldOutSeeds) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("difftop_bc_learning_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const TaskConfig task = LoadTaskConfig("lift_cube");
  RecordOptions rec;
  rec.episodes = 100;
  rec.observations = {"state"};
  rec.progress = false;
  const std::string demos = (dir / "demos.h5").string();
  const RecordStats stats = RecordDemos(task, rec, demos);
  ASSERT_GE(stats.kept, 95);

  TrainRequest request;
  request.obs_mode = "state";
  request.demos_path = demos;
  request.out_dir = (dir / "run").string();
  request.task_name = task.name;
  request.task_config_yaml = ToYaml(task);
  request.progress = false;
  const TrainedPolicy trained = Policies().Train("bc", request);
  EXPECT_LT(trained.summary.final_train_loss, trained.summary.first_loss / 20);

  const std::unique_ptr<Policy> policy = Policies().Load(request.out_dir);
  const std::vector<uint64_t> seeds = EvalSeeds(task, std::nullopt, std::nullopt);
  ASSERT_EQ(seeds.size(), 50u);
  CheckSeedsDisjoint(seeds, task,
                     ReadPolicyMetadata(CheckpointReader(CheckpointPath(request.out_dir))).train_seeds);
  EvalOptions options;
  options.progress = false;
  const EvalSummary s = Summarize(Evaluate(policy.get(), task, seeds, options));
  std::cout << FormatSummary(s);
  EXPECT_GE(s.successes_once, 40) << "BC (state) on lift_cube: " << s.successes_once << "/50";
  EXPECT_EQ(s.failed_episodes, 0);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace difftop
