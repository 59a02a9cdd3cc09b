// The benchmark runner end to end on tests/data/suites/tiny.yaml (lift_cube, state, a tiny BC under two
// entries, 2 training seeds, 3 evaluation episodes): every output file; 1 and 2 workers give
// byte-identical episodes.jsonl (and cells.jsonl, tables); a run killed after its first cell and resumed
// gives the same files as an uninterrupted run; --resume keeps finished cells and redoes changed ones;
// failing, crashing and dependent cells are recorded and the suite goes on; an interrupted worker stops
// the run; a bad suite fails before any work. Workers are the real `difftop bench-cell` processes.
#include "apps/runner.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <regex>

#include "apps/commands.h"
#include "apps/policies.h"
#include "apps/report.h"
#include "learning/policy_checkpoint.h"
#include "core/errors.h"
#include "core/json_io.h"
#include "core/paths.h"
#include "tasks/registry.h"
#include "tests/apps/apps_testing.h"

#ifndef DIFFTOP_EXECUTABLE
#error "tests/CMakeLists.txt defines DIFFTOP_EXECUTABLE (the difftop binary) for the apps tests"
#endif

namespace difftop {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;

std::string TinySuitePath() { return RepoRoot() + "/tests/data/suites/tiny.yaml"; }
std::string TinyBcConfig() { return RepoRoot() + "/tests/data/suites/bc_tiny.yaml"; }

RunnerOptions Options(const std::string& out, int workers) { return testing::QuietBenchOptions(out, workers); }

std::vector<std::string> Lines(const std::string& path) {
  std::vector<std::string> lines;
  std::ifstream in(path);
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  return lines;
}

int CountResults(const std::string& out) {
  int n = 0;
  for (const auto& e : fs::recursive_directory_iterator(out + "/cells"))
    n += e.path().filename() == "result.json";
  return n;
}

// Two tiny runs shared by the tests: 2 workers (w2) and 1 worker (w1).
class RunnerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(fs::temp_directory_path() / ("difftop_runner_test_" + std::to_string(::getpid())));
    fs::remove_all(*root_);
    fs::create_directories(*root_);
    const SuitePlan plan = PlanSuite(LoadSuiteConfig(TinySuitePath()));
    w2_ = new BenchSummary(RunBench(plan, Options(Root("w2"), 2)));
    RunnerOptions one_worker_two_threads = Options(Root("w1"), 1);
    one_worker_two_threads.threads = 2;
    w1_ = new BenchSummary(RunBench(plan, one_worker_two_threads));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
    delete w2_;
    delete w1_;
  }
  static std::string Root(const std::string& name) { return (*root_ / name).string(); }
  static SuitePlan TinyPlan() { return PlanSuite(LoadSuiteConfig(TinySuitePath())); }
  // A suite file in the scratch directory.
  static SuitePlan PlanOf(const std::string& name, const std::string& yaml) {
    return PlanSuite(LoadSuiteConfig(testing::WriteText(Root(name + ".yaml"), yaml)));
  }

  static fs::path* root_;
  static BenchSummary* w2_;
  static BenchSummary* w1_;
};

fs::path* RunnerTest::root_ = nullptr;
BenchSummary* RunnerTest::w2_ = nullptr;
BenchSummary* RunnerTest::w1_ = nullptr;

TEST_F(RunnerTest, RunsEveryCellAndWritesEveryOutput) {
  EXPECT_EQ(w2_->cells, 4);
  EXPECT_EQ(w2_->ok, 4);
  EXPECT_EQ(w2_->failed, 0);
  EXPECT_EQ(w2_->reused, 0);
  const std::string out = Root("w2");
  for (const char* f : {"suite.yaml", "episodes.jsonl", "cells.jsonl", "timing.json", "timing.md", "table.md",
                        "table.csv", "success.png", "loss_lift_cube_state.png"}) {
    EXPECT_TRUE(FileExists(out + "/" + f)) << f;
  }
  // episodes.jsonl: 4 cells x 3 episodes in suite order (entry, then seed), then evaluation seed order,
  // with no wall-clock field.
  const std::vector<BenchEpisode> episodes = ReadBenchEpisodes(out + "/episodes.jsonl");
  ASSERT_EQ(episodes.size(), 12u);
  const std::vector<std::pair<std::string, uint64_t>> cells = {
      {"bc", 0}, {"bc", 1}, {"bc_short", 0}, {"bc_short", 1}};
  for (std::size_t i = 0; i < episodes.size(); ++i) {
    EXPECT_EQ(episodes[i].policy, cells[i / 3].first);
    EXPECT_EQ(episodes[i].train_seed, cells[i / 3].second);
    EXPECT_EQ(episodes[i].record.seed, 100000u + i % 3);
    EXPECT_EQ(episodes[i].record.steps, 60);  // full horizon (stop_after_success_steps: 0)
  }
  EXPECT_THAT(ReadFile(out + "/episodes.jsonl"), Not(HasSubstr("ms_per_action")));
  // Every cell: its resolved spec, checkpoint and configs, log, result and one video.
  const SuitePlan plan = TinyPlan();
  for (const CellSpec& c : plan.cells) {
    const std::string dir = CellDir(out, c.id);
    for (const char* f : {"cell.yaml", "log.txt", "result.json", "checkpoint/checkpoint.h5",
                          "checkpoint/config.yaml", "checkpoint/task.yaml", "checkpoint/train_log.jsonl"}) {
      EXPECT_TRUE(FileExists(dir + "/" + f)) << c.id << " " << f;
    }
    EXPECT_GT(fs::file_size(dir + "/videos/seed_100000.mp4"), 1000u) << c.id;
    EXPECT_FALSE(fs::exists(dir + "/videos/seed_100001.mp4"));
    const CellResult r = CellResultFromJson(ReadJsonFile(dir + "/result.json"));
    EXPECT_EQ(r.status, CellState::kOk) << r.error;
    EXPECT_EQ(r.fingerprint, c.fingerprint);
    EXPECT_TRUE(r.warnings.empty()) << r.warnings.front();  // the video rollout reproduced the episode
    EXPECT_EQ(r.train.steps, c.policy == "bc" ? 40 : 20);
    EXPECT_EQ(LoadYamlFile<CellSpec>(dir + "/cell.yaml", "cell").fingerprint, c.fingerprint);
  }
  EXPECT_TRUE(FileExists(out + "/" + plan.demos[0].file));
  // The table states its rules and has one row and two columns.
  const std::string table = ReadFile(out + "/table.md");
  EXPECT_THAT(table, HasSubstr("# Results of suite `tiny`"));
  EXPECT_THAT(table, HasSubstr("Checkpoint: `last`"));
  EXPECT_THAT(table, HasSubstr("Success: `success_once`"));
  EXPECT_THAT(table, HasSubstr("| task | bc (state) | bc_short (state) |"));
  EXPECT_THAT(table, HasSubstr("| lift_cube | "));
  EXPECT_THAT(table, HasSubstr("(2 seeds x 3)"));
  EXPECT_THAT(table, HasSubstr("| lift_cube | lift_height_m |"));
  EXPECT_THAT(table, Not(HasSubstr("Partial")));
  EXPECT_THAT(ReadFile(out + "/timing.md"), HasSubstr("| bc (state) | 2 | 40 |"));
  // Evaluation during training (validation_eval: every 20 steps, 2 episodes): the learning curves, the
  // validation column, and the logs beside the checkpoints.
  EXPECT_THAT(table, HasSubstr("| task | bc (state) | validation, last 3 | bc_short (state) | validation, last 3 |"));
  const std::string curves = ReadFile(out + "/curves/curves.csv");
  EXPECT_THAT(curves, HasSubstr("\nlift_cube,state,bc,0,20,"));
  EXPECT_THAT(curves, HasSubstr("\nlift_cube,state,bc,1,40,"));
  EXPECT_THAT(curves, HasSubstr("\nlift_cube,state,bc_short,1,20,"));
  EXPECT_EQ(Lines(out + "/curves/curves.csv").size(), 1u + 2 * 2 + 2 * 1);
  EXPECT_TRUE(FileExists(out + "/curves/lift_cube_state_bc.png"));
  EXPECT_TRUE(FileExists(out + "/curves/lift_cube_state_bc_short.png"));
  EXPECT_THAT(ReadFile(CellDir(out, plan.cells[0].id) + "/checkpoint/config.yaml"),
              HasSubstr("validation_eval:\n  every_steps: 20\n  episodes: 2"));
}

TEST_F(RunnerTest, EvaluatesTheLastCheckpointAsDifftopEvalWould) {
  const SuitePlan plan = TinyPlan();
  const CellSpec& c = plan.cells[1];
  const std::string dir = CellDir(Root("w2"), c.id) + "/checkpoint";
  std::unique_ptr<Policy> policy = Policies().Load(dir);
  EvalOptions options;
  options.progress = false;
  const std::vector<EpisodeRecord> again =
      Evaluate(policy.get(), TaskConfigOfCheckpoint(dir), EvalSeeds(plan.tasks[0], std::nullopt, 3), options);
  const std::vector<BenchEpisode> episodes = ReadBenchEpisodes(Root("w2") + "/episodes.jsonl");
  ASSERT_EQ(again.size(), 3u);
  ASSERT_GE(episodes.size(), 6u);  // cell 1's episodes follow cell 0's (a failed cell would have none)
  for (std::size_t i = 0; i < 3; ++i) {
    BenchEpisode e{c.policy, c.policy_kind, c.train_seed, again[i]};
    EXPECT_EQ(DumpJson(BenchEpisodeToJson(e)), DumpJson(BenchEpisodeToJson(episodes[3 + i])));
  }
}

// 2 workers x 1 thread against 1 worker x 2 threads.
TEST_F(RunnerTest, OneAndTwoWorkersGiveByteIdenticalResults) {
  EXPECT_EQ(w1_->ok, 4);
  for (const char* f : {"episodes.jsonl", "cells.jsonl", "table.md", "table.csv"}) {
    EXPECT_EQ(ReadFile(Root("w1") + "/" + f), ReadFile(Root("w2") + "/" + f)) << f;
  }
}

TEST_F(RunnerTest, ReportRebuildsTheTablesFromTheResultsFiles) {
  const std::string copy = Root("report_copy");
  fs::copy(Root("w2"), copy, fs::copy_options::recursive);
  for (const char* f : {"table.md", "table.csv", "timing.md", "success.png", "loss_lift_cube_state.png"}) {
    fs::remove(copy + "/" + f);
  }
  std::vector<std::string> args = {"difftop", "report", copy};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  ASSERT_EQ(Main(static_cast<int>(argv.size()), argv.data()), 0);
  for (const char* f : {"table.md", "table.csv", "timing.md"}) {
    EXPECT_EQ(ReadFile(copy + "/" + f), ReadFile(Root("w2") + "/" + f)) << f;
  }
  EXPECT_TRUE(FileExists(copy + "/success.png"));
  EXPECT_TRUE(FileExists(copy + "/loss_lift_cube_state.png"));
  // The curves too (the copy's were rebuilt from the committed logs).
  fs::remove_all(copy + "/curves");
  ASSERT_EQ(Main(static_cast<int>(argv.size()), argv.data()), 0);
  EXPECT_EQ(ReadFile(copy + "/curves/curves.csv"), ReadFile(Root("w2") + "/curves/curves.csv"));
  EXPECT_TRUE(FileExists(copy + "/curves/lift_cube_state_bc.png"));
  // From episodes.jsonl alone (no suite.yaml, cells.jsonl or logs): the same rows, without the
  // validation columns (which need the logs).
  const std::regex validation_cell(R"( [0-9.]+( \[[^\]]*\])? \((1 seed|[0-9]+ seeds)\) \|)");
  const std::string alone = Root("report_alone");
  fs::create_directories(alone);
  fs::copy_file(Root("w2") + "/episodes.jsonl", alone + "/episodes.jsonl");
  WriteReport(alone);
  const std::vector<std::string> want = Lines(Root("w2") + "/table.md");
  const std::vector<std::string> got = Lines(alone + "/table.md");
  int rows = 0;
  for (const std::string& line : want) {
    if (line.rfind("| lift_cube |", 0) != 0) continue;
    ++rows;
    const std::string without = std::regex_replace(line, validation_cell, "");
    EXPECT_NE(std::find(got.begin(), got.end(), without), got.end()) << without;
  }
  EXPECT_EQ(rows, 4);  // per-seed (success_once, success_at_end), pooled and metric rows
  EXPECT_TRUE(FileExists(alone + "/success.png"));
}

TEST_F(RunnerTest, ResumeKeepsFinishedCellsAndRefusesToOverwriteWithout) {
  const std::string copy = Root("resume_copy");
  fs::copy(Root("w2"), copy, fs::copy_options::recursive);
  const SuitePlan plan = TinyPlan();
  try {
    RunBench(plan, Options(copy, 2));
    ADD_FAILURE() << "expected a ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("already holds the results of 4 cells: pass --resume"));
  }
  RunnerOptions o = Options(copy, 2);
  o.resume = true;
  const BenchSummary s = RunBench(plan, o);
  EXPECT_EQ(s.reused, 4);
  EXPECT_EQ(s.ok, 4);
  EXPECT_EQ(ReadFile(copy + "/episodes.jsonl"), ReadFile(Root("w2") + "/episodes.jsonl"));
  // A changed entry (bc_short: 25 steps) is redone; the others are kept.
  std::string yaml = ReadFile(TinySuitePath());
  yaml.replace(yaml.find("steps: 20"), 9, "steps: 25");
  yaml.replace(yaml.find("config: bc_tiny.yaml"), 20, "config: " + TinyBcConfig());
  yaml.replace(yaml.find("config: bc_tiny.yaml"), 20, "config: " + TinyBcConfig());
  const BenchSummary changed = RunBench(PlanOf("tiny_changed", yaml), o);
  EXPECT_EQ(changed.reused, 2);
  EXPECT_EQ(changed.ok, 4);
  const CellResult r = CellResultFromJson(
      ReadJsonFile(CellDir(copy, "lift_cube/state/bc_short/seed1") + "/result.json"));
  EXPECT_EQ(r.train.steps, 25);
}

TEST_F(RunnerTest, AKilledRunResumesToTheSameResultsAsAnUninterruptedOne) {
  const std::string out = Root("killed");
  const SuitePlan plan = TinyPlan();
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    RunnerOptions o = Options(out, 2);
    o.kill_after_cells = 1;  // SIGKILL right after the first recorded cell; its workers die with it
    try {
      RunBench(plan, o);
    } catch (...) {
    }
    ::_exit(3);  // not reached when the hook works
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the runner was not killed (status " << status << ")";
  EXPECT_EQ(WTERMSIG(status), SIGKILL);
  const int recorded = CountResults(out);
  EXPECT_GE(recorded, 1);
  EXPECT_LT(recorded, 4);
  EXPECT_THAT(ReadFile(out + "/table.md"), HasSubstr("**Partial**"));
  RunnerOptions o = Options(out, 2);
  o.resume = true;
  const BenchSummary s = RunBench(plan, o);
  EXPECT_EQ(s.reused, recorded);
  EXPECT_EQ(s.ok, 4);
  for (const char* f : {"episodes.jsonl", "cells.jsonl", "table.md", "table.csv"}) {
    EXPECT_EQ(ReadFile(out + "/" + f), ReadFile(Root("w2") + "/" + f)) << f;
  }
}

TEST_F(RunnerTest, ResumeFromAFreshCloneRedoesTheBaseCellsThatUnfinishedDependentsNeed) {
  // A committed results directory holds no demonstrations or checkpoints (git-ignored). Resuming it with
  // an unfinished dependent must retrain its base (deterministically: the same result) and finish.
  const SuitePlan plan = PlanOf("dependent", R"(name: dependent
tasks: [{task: lift_cube}]
demos: 4
eval_episodes: 2
videos: 0
policies:
  - {name: bc, config: )" + TinyBcConfig() + R"(}
  - {name: residual+bc, policy: residual, base: bc, config: )" +
                                                 RepoRoot() + R"(/tests/data/suites/residual_tiny.yaml}
)");
  const std::string out = Root("dependent");
  ASSERT_EQ(RunBench(plan, Options(out, 2)).ok, 2);
  const std::string bc_result = ReadFile(CellDir(out, "lift_cube/state/bc/seed0") + "/result.json");
  const std::string episodes = ReadFile(out + "/episodes.jsonl");
  // The "fresh clone": no demos, no checkpoints, and the dependent's result gone.
  const std::string clone = Root("dependent_clone");
  fs::copy(out, clone, fs::copy_options::recursive);
  fs::remove_all(clone + "/demos");
  for (const char* cell : {"lift_cube/state/bc/seed0", "lift_cube/state/residual+bc/seed0"}) {
    fs::remove_all(CellDir(clone, cell) + "/checkpoint");
  }
  fs::remove(CellDir(clone, "lift_cube/state/residual+bc/seed0") + "/result.json");
  RunnerOptions o = Options(clone, 2);
  o.resume = true;
  const BenchSummary s = RunBench(plan, o);
  EXPECT_EQ(s.reused, 0);  // the bc cell ran again for its checkpoint
  EXPECT_EQ(s.ok, 2);
  EXPECT_EQ(s.failed, 0);
  EXPECT_TRUE(FileExists(CheckpointPath(CellDir(clone, "lift_cube/state/residual+bc/seed0") + "/checkpoint")));
  // Same results as the original run, apart from the measured times.
  EXPECT_EQ(ReadFile(clone + "/episodes.jsonl"), episodes);
  const CellResult before = CellResultFromJson(ParseJson(bc_result));
  const CellResult after =
      CellResultFromJson(ReadJsonFile(CellDir(clone, "lift_cube/state/bc/seed0") + "/result.json"));
  EXPECT_EQ(after.train.final_train_loss, before.train.final_train_loss);
  EXPECT_EQ(after.fingerprint, before.fingerprint);
  // Resuming the finished clone keeps both cells (the checkpoints exist now).
  EXPECT_EQ(RunBench(plan, o).reused, 2);
}

// Reference rows run without demonstrations or training, one cell per task and mode; a reference-only
// (task, mode) records no demonstrations. The expert succeeds where noop does not, and the table shows
// them as reference runs.
TEST_F(RunnerTest, ReferenceRowsRunUntrainedOnTheTestSeeds) {
  const SuitePlan plan = PlanOf("reference", R"(name: reference
tasks: [{task: lift_cube}]
seeds: [3, 4]
eval_episodes: 2
videos: 1
policies:
  - {name: noop}
  - {name: expert}
)");
  ASSERT_EQ(plan.cells.size(), 2u);
  const std::string out = Root("reference");
  const BenchSummary s = RunBench(plan, Options(out, 2));
  EXPECT_EQ(s.ok, 2);
  EXPECT_FALSE(fs::exists(out + "/" + plan.demos[0].file));  // nobody needed them
  const CellResult noop = CellResultFromJson(ReadJsonFile(CellDir(out, "lift_cube/state/noop/seed3") + "/result.json"));
  const CellResult expert =
      CellResultFromJson(ReadJsonFile(CellDir(out, "lift_cube/state/expert/seed3") + "/result.json"));
  EXPECT_EQ(noop.train.steps, 0);
  EXPECT_FALSE(fs::exists(CellDir(out, "lift_cube/state/noop/seed3") + "/checkpoint"));
  ASSERT_EQ(expert.episodes.size(), 2u);
  EXPECT_EQ(expert.episodes[0].seed, static_cast<uint64_t>(plan.tasks[0].eval.seed_start));
  for (const EpisodeRecord& e : noop.episodes) EXPECT_FALSE(e.success_once);
  int expert_successes = 0;
  for (const EpisodeRecord& e : expert.episodes) expert_successes += e.success_once ? 1 : 0;
  EXPECT_GE(expert_successes, 1);
  EXPECT_TRUE(expert.warnings.empty()) << expert.warnings[0];  // the video rollout reproduced the episode
  EXPECT_THAT(ReadFile(out + "/table.md"), HasSubstr("(reference, 1 run x 2)"));
}

// A config error in a policy YAML is caught by PlanSuite (tests/apps/reliability_test.cc); here a cell
// fails in training (bc takes no base policy) and its dependent is recorded without running.
TEST_F(RunnerTest, FailedCellsAreRecordedWithTheirErrorAndTheSuiteGoesOn) {
  const SuitePlan plan = PlanOf("failing", R"(name: failing
tasks: [{task: lift_cube}]
demos: 4
eval_episodes: 2
videos: 0
policies:
  - {name: broken, policy: bc, base: bc, config: )" + TinyBcConfig() +
                                               R"(}
  - {name: on_broken, policy: bc, base: broken, config: )" +
                                               TinyBcConfig() + R"(}
  - {name: bc, config: )" + TinyBcConfig() + R"(}
)");
  const std::string out = Root("failing");
  const BenchSummary s = RunBench(plan, Options(out, 2));
  EXPECT_EQ(s.ok, 1);
  EXPECT_EQ(s.failed, 2);
  const std::vector<CellStatus> cells = ReadCellStatuses(out + "/cells.jsonl");
  ASSERT_EQ(cells.size(), 3u);
  EXPECT_EQ(cells[0].status, CellState::kFailed);
  EXPECT_THAT(cells[0].error, HasSubstr("training: "));
  EXPECT_THAT(cells[0].error, HasSubstr("takes no base policy"));
  EXPECT_EQ(cells[1].status, CellState::kFailed);
  EXPECT_THAT(cells[1].error, HasSubstr("base broken failed: training: "));
  EXPECT_FALSE(FileExists(CellDir(out, cells[1].cell) + "/log.txt"));  // never ran
  EXPECT_EQ(cells[2].status, CellState::kOk);
  EXPECT_EQ(ReadBenchEpisodes(out + "/episodes.jsonl").size(), 2u);  // bc's
  const std::string table = ReadFile(out + "/table.md");
  EXPECT_THAT(table, HasSubstr("| lift_cube | failed | failed | "));
  EXPECT_THAT(table, HasSubstr("## Failed cells"));
  EXPECT_THAT(table, HasSubstr("- `lift_cube/state/on_broken/seed0`: base broken failed"));
}

// A wrapper around difftop whose worker for seed 1 dies by `signal` before running.
std::string WrapperScript(const std::string& path, const std::string& signal) {
  testing::WriteText(path, "#!/bin/sh\nulimit -c 0\ncase \"$*\" in *seed1*) kill -" + signal + " $$ ;; esac\nexec " +
                      std::string(DIFFTOP_EXECUTABLE) + " \"$@\"\n");
  fs::permissions(path, fs::perms::owner_all);
  return path;
}

TEST_F(RunnerTest, CrashedWorkersAreRecordedAndInterruptedOnesStopTheRun) {
  const std::string yaml = R"(name: crash
tasks: [{task: lift_cube}]
seeds: [0, 1]
demos: 4
eval_episodes: 2
videos: 0
policies: [{name: bc, config: )" +
                           TinyBcConfig() + "}]\n";
  const SuitePlan plan = PlanOf("crash", yaml);
  RunnerOptions o = Options(Root("crash"), 1);
  o.executable = WrapperScript(Root("segv.sh"), "SEGV");
  const BenchSummary s = RunBench(plan, o);
  EXPECT_EQ(s.ok, 1);
  EXPECT_EQ(s.failed, 1);
  const std::vector<CellStatus> cells = ReadCellStatuses(Root("crash") + "/cells.jsonl");
  EXPECT_EQ(cells[1].status, CellState::kFailed);
  EXPECT_THAT(cells[1].error, HasSubstr("worker killed by signal 11"));

  o.out_dir = Root("interrupted");
  o.executable = WrapperScript(Root("term.sh"), "TERM");
  try {
    RunBench(plan, o);
    ADD_FAILURE() << "expected the run to stop";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("interrupted"));
    EXPECT_THAT(e.what(), HasSubstr("--resume"));
  }
  EXPECT_EQ(CountResults(Root("interrupted")), 1);  // seed 1 is not recorded: it is redone on resume
  o.executable = DIFFTOP_EXECUTABLE;
  o.resume = true;
  const BenchSummary resumed = RunBench(plan, o);
  EXPECT_EQ(resumed.reused, 1);
  EXPECT_EQ(resumed.ok, 2);
}

TEST_F(RunnerTest, ABadSuiteFailsBeforeAnyWorkWithALocatedMessage) {
  const std::string suite = testing::WriteText(Root("bad.yaml"),
                                      "name: bad\ntasks: [{task: lift_cube}]\npolicies:\n"
                                      "  - {name: bc}\n  - {name: nope}\n");
  const std::string out = Root("bad_out");
  std::vector<std::string> args = {"difftop", "bench", "--suite", suite, "--out", out, "--quiet"};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(Main(static_cast<int>(argv.size()), argv.data()), 2);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_THAT(err, HasSubstr(suite + ":5:5: policies[1] (nope): unknown policy 'nope'"));
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(RunnerTest, RejectsBadOptions) {
  const SuitePlan plan = TinyPlan();
  RunnerOptions o = Options(Root("opts"), 0);
  EXPECT_THROW(RunBench(plan, o), ConfigError);
  o.workers = 1;
  o.executable = Root("no_such_binary");
  try {
    RunBench(plan, o);
    ADD_FAILURE() << "expected a ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("the worker executable is missing"));
  }
}

}  // namespace
}  // namespace difftop
