// Evaluation: a fixed checkpoint evaluated twice gives identical JSON lines once the wall-clock field
// "ms_per_action" is removed (it is the only non-deterministic field); the JSON layout, its round trip,
// the summary's Wilson interval, the seed rules and failure records; and the train / eval commands.
#include "apps/evaluate.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "apps/commands.h"
#include "apps/policies.h"
#include "baselines/bc.h"
#include "core/errors.h"
#include "core/paths.h"
#include "tasks/demos.h"
#include "tasks/registry.h"
#include "tests/apps/main_testing.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;

template <class E, class F>
std::string ErrorOf(F f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return "";
}

class EvaluateTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = std::filesystem::temp_directory_path() / ("difftop_test_" + std::to_string(::getpid()) + "_" +
                                                     info->test_suite_name() + "_" + info->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

  // Records a few lift_cube demonstrations and trains a small BC on them; returns the checkpoint dir.
  std::string TrainSmallBc(const std::string& mode) {
    const TaskConfig task = LoadTaskConfig("lift_cube");
    RecordOptions rec;
    rec.episodes = 4;
    rec.observations = {mode};
    rec.progress = false;
    const std::string demos = Path("demos_" + mode + ".h5");
    RecordDemos(task, rec, demos);
    BcConfig c;
    c.encoder.latent_dim = 16;
    c.encoder.state.hidden_dims = {32};
    c.encoder.image.image_size = 32;  // the 84 x 84 camera is resized
    c.encoder.image.channels = 4;
    c.encoder.image.kernels = {3, 3};
    c.encoder.image.strides = {2, 2};
    c.head.hidden_dims = {32};
    c.train.steps = 20;
    c.train.batch_size = 8;
    c.train.val_fraction = 0.0;
    const std::string config = Path("bc_" + mode + ".yaml");
    std::ofstream(config) << ToYaml(c);
    TrainRequest request;
    request.config_path = config;
    request.obs_mode = mode;
    request.demos_path = demos;
    request.out_dir = Path("run_" + mode);
    request.task_name = task.name;
    request.task_config_yaml = ToYaml(task);
    request.progress = false;
    Policies().Train("bc", request);
    return request.out_dir;
  }

  static std::string WithoutTiming(const std::vector<EpisodeRecord>& records) {
    std::string out;
    for (const EpisodeRecord& r : records) {
      Json j = EpisodeToJson(r);
      EXPECT_TRUE(j.contains("ms_per_action"));
      EraseKeys(&j, {"ms_per_action"});
      out += DumpJson(j) + "\n";
    }
    return out;
  }

 private:
  std::filesystem::path dir_;
};

TEST_F(EvaluateTest, AFixedCheckpointGivesIdenticalJsonlTwice) {
  for (const std::string mode : {"state", "rgb"}) {
    const std::string dir = TrainSmallBc(mode);
    const TaskConfig task = TaskConfigOfCheckpoint(dir);
    const std::vector<uint64_t> seeds = {100000, 100001};
    EvalOptions options;
    options.progress = false;
    std::unique_ptr<Policy> a = Policies().Load(dir), b = Policies().Load(dir);
    const std::vector<EpisodeRecord> ra = Evaluate(a.get(), task, seeds, options);
    const std::vector<EpisodeRecord> rb = Evaluate(b.get(), task, seeds, options);
    // The same policy object evaluated again (Reset clears its history) gives the same too.
    const std::vector<EpisodeRecord> rc = Evaluate(a.get(), task, seeds, options);
    ASSERT_EQ(ra.size(), 2u);
    EXPECT_EQ(WithoutTiming(ra), WithoutTiming(rb)) << mode;
    EXPECT_EQ(WithoutTiming(ra), WithoutTiming(rc)) << mode;
    for (const EpisodeRecord& r : ra) {
      EXPECT_EQ(r.task, "lift_cube");
      EXPECT_EQ(r.policy, "bc");
      EXPECT_EQ(r.obs, mode);
      EXPECT_TRUE(r.failure.empty()) << r.failure;
      EXPECT_EQ(r.steps, task.horizon_steps) << "stop_after_success_steps = 0 runs the whole horizon";
      ASSERT_TRUE(r.metrics.count("lift_height_m"));
      EXPECT_TRUE(std::isfinite(r.metrics.at("lift_height_m")));
      EXPECT_GE(r.max_metrics.at("lift_height_m"), r.metrics.at("lift_height_m"));
      EXPECT_GT(r.ms_per_action, 0.0);
    }
    // The file the command writes holds the same lines.
    WriteEpisodesJsonl(Path("episodes.jsonl"), ra);
    EXPECT_EQ(WithoutTiming(ReadEpisodesJsonl(Path("episodes.jsonl"))), WithoutTiming(ra));
  }
}

TEST(EpisodeRecords, JsonLayoutAndRoundTrip) {
  EpisodeRecord r;
  r.task = "lift_cube";
  r.policy = "bc";
  r.obs = "state";
  r.seed = 100003;
  r.success_once = true;
  r.metrics["lift_height_m"] = 0.125;
  r.max_metrics["lift_height_m"] = 0.25;
  r.steps = 60;
  r.ms_per_action = 0.5;
  EXPECT_EQ(DumpJson(EpisodeToJson(r)),
            R"({"task":"lift_cube","policy":"bc","obs":"state","seed":100003,"success_once":true,)"
            R"("success_at_end":false,"lift_height_m":0.125,"max_lift_height_m":0.25,"steps":60,)"
            R"("ms_per_action":0.5,"numerical_failures":0,"failure":null})");
  r.failure = "empty point cloud";
  r.metrics["coverage"] = std::numeric_limits<double>::quiet_NaN();
  const EpisodeRecord back = EpisodeFromJson(ParseJson(DumpJson(EpisodeToJson(r))));
  EXPECT_EQ(back.seed, r.seed);
  EXPECT_EQ(back.success_once, true);
  EXPECT_EQ(back.failure, "empty point cloud");
  EXPECT_EQ(back.metrics.at("lift_height_m"), 0.125);
  EXPECT_TRUE(std::isnan(back.metrics.at("coverage")));
  EXPECT_EQ(back.max_metrics.at("lift_height_m"), 0.25);
  EXPECT_EQ(DumpJson(EpisodeToJson(back)), DumpJson(EpisodeToJson(r)));
}

TEST(EpisodeRecords, SummaryHasTheWilsonIntervalAndIgnoresUnmeasuredMetrics) {
  std::vector<EpisodeRecord> records(4);
  for (int i = 0; i < 4; ++i) {
    records[i].success_once = i < 3;
    records[i].success_at_end = i < 2;
    records[i].metrics["lift_height_m"] = i < 3 ? 0.1 * (i + 1) : std::numeric_limits<double>::quiet_NaN();
    records[i].steps = i < 3 ? 60 : 0;
    records[i].ms_per_action = 2.0 * i;
    records[i].failure = i < 3 ? "" : "empty point cloud at reset";
  }
  const EvalSummary s = Summarize(records);
  EXPECT_EQ(s.successes_once, 3);
  EXPECT_EQ(s.successes_at_end, 2);
  EXPECT_DOUBLE_EQ(s.success_rate(), 0.75);
  EXPECT_NEAR(s.success_once_ci.lo, 0.3006, 1e-4);
  EXPECT_NEAR(s.success_once_ci.hi, 0.9544, 1e-4);
  EXPECT_NEAR(s.mean_metrics.at("lift_height_m"), 0.2, 1e-12);
  EXPECT_DOUBLE_EQ(s.mean_ms_per_action, 2.0) << "episodes without steps have no timing";
  EXPECT_EQ(s.failed_episodes, 1);
  const std::string text = FormatSummary(s);
  EXPECT_THAT(text, HasSubstr("success        0.75 [0.30, 0.95] (3/4 episodes, 95% Wilson)"));
  EXPECT_THAT(text, HasSubstr("success at end 0.50 [0.15, 0.85] (2/4 episodes, 95% Wilson)"));
  EXPECT_THAT(text, HasSubstr("mean lift_height_m 0.2000"));
  EXPECT_THAT(text, HasSubstr("1 episodes ended by a failure"));
}

TEST(EvalSeeds, DefaultToTheEvalSplitAndMustNotTouchTrainingSeeds) {
  const TaskConfig task = LoadTaskConfig("lift_cube");
  const std::vector<uint64_t> seeds = EvalSeeds(task, std::nullopt, std::nullopt);
  ASSERT_EQ(seeds.size(), static_cast<std::size_t>(task.eval.episodes));
  EXPECT_EQ(seeds.front(), 100000u);
  EXPECT_EQ(EvalSeeds(task, 7, 3), (std::vector<uint64_t>{7, 8, 9}));
  EXPECT_NO_THROW(CheckSeedsDisjoint(seeds, task, {0, 1, 2}));
  EXPECT_THAT(ErrorOf<ConfigError>([&] { CheckSeedsDisjoint(EvalSeeds(task, 98, 5), task, {}); }),
              HasSubstr("evaluation seed 98 is a training seed (the task's demonstrations use [0, 100))"));
  EXPECT_THAT(ErrorOf<ConfigError>([&] {
                CheckSeedsDisjoint({500, 501}, task, {501});
              }),
              HasSubstr("evaluation seed 501 is a training seed"));
  EXPECT_THAT(ErrorOf<ConfigError>([&] { EvalSeeds(task, 100000, 0); }), HasSubstr("--episodes: must be >= 1"));
  EXPECT_THAT(ErrorOf<ConfigError>([&] { EvalSeeds(task, -1, 3); }), HasSubstr("--seed-start: must be >= 0"));
}

// A policy that always outputs the same action (NaN to test the failure path).
class ConstantPolicy : public Policy {
 public:
  explicit ConstantPolicy(float value) : value_(value) {}
  std::string kind() const override { return "constant"; }
  std::string observation_mode() const override { return "state"; }
  void Reset(uint64_t) override {}
  Eigen::VectorXf Act(const Observation&) override { return Eigen::VectorXf::Constant(5, value_); }
  int action_dim() const override { return 5; }
  void Save(const std::string&) const override {}

 private:
  float value_;
};

TEST(EvalSeeds, SplitsChooseTheRangeAndTuningSeedsStayOffDemosAndTest) {
  const TaskConfig task = LoadTaskConfig("lift_cube");
  EXPECT_EQ(EvalSeeds(task, EvalSplit::kTest, std::nullopt, std::nullopt), EvalSeeds(task, std::nullopt, std::nullopt));
  const std::vector<uint64_t> validation = EvalSeeds(task, EvalSplit::kValidation, std::nullopt, std::nullopt);
  ASSERT_EQ(validation.size(), static_cast<std::size_t>(task.validation.episodes));
  EXPECT_EQ(validation.front(), static_cast<uint64_t>(task.validation.seed_start));
  EXPECT_NO_THROW(CheckTuningSeeds(validation, task, {"cell.yaml"}));
  try {
    CheckTuningSeeds({50000, 100003}, task, {"cell.yaml"});
    ADD_FAILURE() << "expected a ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("cell.yaml: seed 100003 of an evaluation used for training or tuning is in "
                                    "lift_cube's eval (test) range [100000, 100050): tune on the validation seeds "
                                    "from 50000 only"));
  }
  EXPECT_THROW(CheckTuningSeeds({7}, task, {"x"}), ConfigError);  // a demonstration seed
  std::string err;
  EXPECT_EQ(testing::RunMain({"eval", "--checkpoint", "/nonexistent", "--split", "tuning"}, &err), 2);
  EXPECT_THAT(err, HasSubstr("--split: must be one of test, validation, not 'tuning'"));
}

TEST(Evaluate, RecordsFailuresInsteadOfThrowing) {
  const TaskConfig task = LoadTaskConfig("lift_cube");
  ConstantPolicy nan_policy(std::numeric_limits<float>::quiet_NaN()), still(0.0f);
  EvalOptions options;
  options.progress = false;
  const std::vector<EpisodeRecord> bad = Evaluate(&nan_policy, task, {100000}, options);
  ASSERT_EQ(bad.size(), 1u);
  EXPECT_EQ(bad[0].failure, "non-finite action");
  EXPECT_EQ(bad[0].steps, 0);
  EXPECT_FALSE(bad[0].success_once);
  EXPECT_TRUE(std::isnan(bad[0].metrics.at("lift_height_m")));
  const std::vector<EpisodeRecord> idle = Evaluate(&still, task, {100000}, options);
  EXPECT_TRUE(idle[0].failure.empty());
  EXPECT_EQ(idle[0].steps, task.horizon_steps);
  EXPECT_FALSE(idle[0].success_once);
  EXPECT_NEAR(idle[0].metrics.at("lift_height_m"), 0.0, 1e-3);
}

TEST_F(EvaluateTest, TrainAndEvalCommandsWriteTheirFilesAndRejectTrainingSeeds) {
  const TaskConfig task = LoadTaskConfig("lift_cube");
  RecordOptions rec;
  rec.episodes = 3;
  rec.progress = false;
  const std::string demos = Path("demos.h5");
  RecordDemos(task, rec, demos);
  const std::string config = Path("bc.yaml");
  std::ofstream(config) << "head: {hidden_dims: [16]}\nencoder: {latent_dim: 8, state: {hidden_dims: [16]}}\n"
                           "train: {batch_size: 4, val_fraction: 0.0}\n";
  const std::string out = Path("run");
  std::vector<std::string> train = {"difftop", "train", "--task",   "lift_cube", "--policy", "bc",
                                    "--obs",   "state", "--demos",  demos,       "--out",    out,
                                    "--steps", "5",     "--config", config,      "--quiet"};
  std::vector<char*> argv;
  for (std::string& s : train) argv.push_back(s.data());
  ASSERT_EQ(Main(static_cast<int>(argv.size()), argv.data()), 0);
  EXPECT_TRUE(FileExists(out + "/checkpoint.h5"));
  EXPECT_TRUE(FileExists(out + "/config.yaml"));
  EXPECT_TRUE(FileExists(out + "/task.yaml"));
  EXPECT_TRUE(FileExists(out + "/train_log.jsonl"));
  std::vector<std::string> eval = {"difftop", "eval",  "--checkpoint",  out,      "--episodes",
                                   "2",       "--out", Path("e.jsonl"), "--quiet"};
  argv.clear();
  for (std::string& s : eval) argv.push_back(s.data());
  ASSERT_EQ(Main(static_cast<int>(argv.size()), argv.data()), 0);
  EXPECT_EQ(ReadEpisodesJsonl(Path("e.jsonl")).size(), 2u);
  // Seeds 1 and 2 were recorded as demonstrations: exit status 2 (bad input), nothing written.
  std::vector<std::string> overlap = {"difftop", "eval",  "--checkpoint",    out,      "--seed-start",
                                      "1",       "--out", Path("bad.jsonl"), "--quiet"};
  argv.clear();
  for (std::string& s : overlap) argv.push_back(s.data());
  EXPECT_EQ(Main(static_cast<int>(argv.size()), argv.data()), 2);
  EXPECT_FALSE(FileExists(Path("bad.jsonl")));
  // An observation mode the demonstrations lack is a data error naming how to record it.
  std::vector<std::string> rgb = {"difftop", "train",   "--task", "lift_cube", "--policy", "bc",     "--obs",
                                  "rgb",     "--demos", demos,    "--out",     Path("r"),  "--quiet"};
  argv.clear();
  for (std::string& s : rgb) argv.push_back(s.data());
  EXPECT_EQ(Main(static_cast<int>(argv.size()), argv.data()), 2);
}

}  // namespace
}  // namespace difftop
