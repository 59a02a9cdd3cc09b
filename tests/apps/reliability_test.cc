// No lost or corrupted outputs (README "Reliability"): two bench runs into one --out (the second fails at
// once naming the holder, the first's demonstrations verify), a truncated cached demonstration file is
// recorded again rather than reused, `demos --out existing.h5` that fails leaves the old file
// byte-identical and no temporary, a cached demonstration file or a base checkpoint of an older difftop
// (which this one no longer reads) is recorded or trained again, a worker killed by SIGKILL is retried
// once and the retry recorded, --resume reruns cells failed by a signal, `bench` exits 3 with failed
// cells, and bad output paths and options fail before any work. Tiny suites (lift_cube, state, a 40-step
// BC, 4 demonstrations).
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

#include "apps/commands.h"
#include "apps/runner.h"
#include "apps/suite.h"
#include "core/checkpoint.h"
#include "core/demo_file.h"
#include "core/errors.h"
#include "core/json_io.h"
#include "core/paths.h"
#include "learning/policy_checkpoint.h"
#include "tests/apps/apps_testing.h"
#include "tests/baselines/baselines_testing.h"
#include "tests/apps/main_testing.h"

#ifndef DIFFTOP_EXECUTABLE
#error "tests/CMakeLists.txt defines DIFFTOP_EXECUTABLE (the difftop binary) for the apps tests"
#endif

namespace difftop {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::Shell;
using testing::WriteText;

using testing::RunMain;

std::vector<std::string> TempFiles(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.path().string().ends_with(".tmp")) out.push_back(e.path().string());
  }
  return out;
}

class ReliabilityTest : public testing::ScratchDirTest {
 protected:
  std::string Root(const std::string& name) const { return Path(name); }

  // A suite of one lift_cube/state BC entry (plus `extra` policy lines) over `seeds`.
  std::string Suite(const std::string& name, const std::string& seeds, const std::string& extra = "") const {
    const std::string bc = RepoRoot() + "/tests/data/suites/bc_tiny.yaml";
    return WriteText(Root(name + ".yaml"), "name: " + name + "\ntasks: [{task: lift_cube}]\nobservations: [state]\n"
                                           "seeds: " + seeds + "\ndemos: 4\neval_episodes: 2\nvideos: 0\n"
                                           "policies:\n  - {name: bc, config: " + bc + "}\n" + extra);
  }
  RunnerOptions Options(const std::string& out) const { return testing::QuietBenchOptions(out, 1); }
  // RunBench on `out` with --resume and progress lines; *err gets what it wrote to stderr.
  BenchSummary ResumeCapturingStderr(const SuitePlan& plan, const std::string& out, std::string* err) const {
    RunnerOptions o = Options(out);
    o.resume = true;
    o.progress = true;
    ::testing::internal::CaptureStderr();
    const BenchSummary s = RunBench(plan, o);
    *err = ::testing::internal::GetCapturedStderr();
    return s;
  }
  // A wrapper of difftop whose worker for seed 1 kills itself with SIGKILL: the first time only
  // (`once`), or every time.
  std::string KillingWrapper(bool once) const {
    const std::string marker = Root("killed_once");
    const std::string kill = once ? "[ -e " + marker + " ] || { touch " + marker + "; kill -KILL $$; }"
                                  : "kill -KILL $$";
    const std::string path = WriteText(Root(once ? "kill_once.sh" : "kill_always.sh"),
                                       "#!/bin/sh\ncase \"$*\" in *seed1*) " + kill + " ;; esac\nexec " +
                                           std::string(DIFFTOP_EXECUTABLE) + " \"$@\"\n");
    fs::permissions(path, fs::perms::owner_all);
    return path;
  }

};

TEST_F(ReliabilityTest, ASecondBenchIntoTheSameOutFailsAtOnceNamingTheHolder) {
  const std::string suite = Suite("locked", "[0]");
  const std::string out = Root("out");
  // The first run, in the background: the real CLI.
  const pid_t first = ::fork();
  if (first == 0) {
    ::execl(DIFFTOP_EXECUTABLE, DIFFTOP_EXECUTABLE, "bench", "--suite", suite.c_str(), "--out", out.c_str(),
            "--workers", "1", "--quiet", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (!(FileExists(out + "/.lock") && ReadFile(out + "/.lock").find("pid ") != std::string::npos) &&
         std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const SuitePlan plan = PlanSuite(LoadSuiteConfig(suite));
  std::string error;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    RunBench(plan, Options(out));
  } catch (const ConfigError& e) {
    error = e.what();
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  int status = 0;
  ::waitpid(first, &status, 0);
  EXPECT_THAT(error, HasSubstr(out + ": another run is writing this directory (pid " + std::to_string(first)));
  EXPECT_THAT(error, HasSubstr("command difftop bench --suite locked --out " + out));
  EXPECT_LT(seconds, 5.0);  // at once, not after waiting for the first
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
  // The first run's demonstrations are complete and verify.
  EXPECT_EQ(VerifyDemoFile(out + "/" + plan.demos[0].file).cache_key, plan.demos[0].cache_key);
  EXPECT_TRUE(TempFiles(out).empty());
  // The lock went with its holder: the directory can be resumed.
  RunnerOptions o = Options(out);
  o.resume = true;
  EXPECT_EQ(RunBench(plan, o).reused, 1);
}

TEST_F(ReliabilityTest, ATruncatedCachedDemoFileIsRecordedAgainNotReused) {
  const SuitePlan plan = PlanSuite(LoadSuiteConfig(Suite("cache", "[0, 1]")));
  const std::string out = Root("out");
  ASSERT_EQ(RunBench(plan, Options(out)).ok, 2);
  const std::string demos = out + "/" + plan.demos[0].file;
  const std::string good = ReadFile(demos);
  fs::resize_file(demos, good.size() / 2);
  fs::remove_all(CellDir(out, plan.cells[1].id));  // a cell to run, which needs the demonstrations
  std::string err;
  const BenchSummary s = ResumeCapturingStderr(plan, out, &err);
  EXPECT_EQ(s.reused, 1);
  EXPECT_EQ(s.ok, 2);
  EXPECT_THAT(err, HasSubstr("demos lift_cube/state: the cached file is not reused: " + demos));
  EXPECT_THAT(err, HasSubstr("truncated"));
  const DemoFileInfo info = VerifyDemoFile(demos);  // recorded again, complete
  EXPECT_EQ(info.num_demos, 4);
  EXPECT_EQ(info.cache_key, plan.demos[0].cache_key);
  // A file made from other inputs (another cache key) is not reused either.
  SuitePlan other = plan;
  other.demos[0].cache_key = "0000000000000000";
  fs::remove_all(CellDir(out, plan.cells[1].id));
  ResumeCapturingStderr(other, out, &err);
  EXPECT_THAT(err, HasSubstr("is not 0000000000000000 (made from other inputs)"));
}

// A file written by an older difftop (tests/data/older_difftop/): variable-length strings and no whole-file
// digest, which this one no longer reads (core/h5.h).
std::string OlderFile(const std::string& name) { return RepoRoot() + "/tests/data/older_difftop/" + name; }

TEST_F(ReliabilityTest, ACachedDemoFileOfAnOlderDifftopIsRecordedAgainNotReused) {
  const SuitePlan plan = PlanSuite(LoadSuiteConfig(Suite("older", "[0, 1]")));
  const std::string out = Root("out");
  ASSERT_EQ(RunBench(plan, Options(out)).ok, 2);
  const std::string demos = out + "/" + plan.demos[0].file;
  fs::copy_file(OlderFile("lift_cube_state_1.h5"), demos, fs::copy_options::overwrite_existing);
  fs::remove_all(CellDir(out, plan.cells[1].id));  // a cell to run, which needs the demonstrations
  std::string err;
  const BenchSummary s = ResumeCapturingStderr(plan, out, &err);
  EXPECT_EQ(s.reused, 1);
  EXPECT_EQ(s.ok, 2);
  EXPECT_EQ(s.failed, 0);
  EXPECT_THAT(
      err,
      HasSubstr("demos lift_cube/state: the cached file is not reused: " + demos +
                ": /data@format: attribute is a variable-length string and the file has no difftop digest"));
  const DemoFileInfo info = VerifyDemoFile(demos);  // recorded again, with this difftop's strings
  EXPECT_EQ(info.num_demos, 4);
  EXPECT_EQ(info.cache_key, plan.demos[0].cache_key);
}

TEST_F(ReliabilityTest, ABaseCheckpointOfAnOlderDifftopIsTrainedAgainOnResume) {
  const std::string residual = RepoRoot() + "/tests/data/suites/residual_tiny.yaml";
  const SuitePlan plan = PlanSuite(LoadSuiteConfig(
      Suite("older_base", "[0]",
            "  - {name: residual+bc, policy: residual, base: bc, config: " + residual + "}\n")));
  const std::string out = Root("out");
  ASSERT_EQ(RunBench(plan, Options(out)).ok, 2);
  const std::string base = CheckpointPath(CellDir(out, "lift_cube/state/bc/seed0") + "/checkpoint");
  fs::copy_file(OlderFile("bc_tiny_checkpoint.h5"), base, fs::copy_options::overwrite_existing);
  const std::string dependent = CellDir(out, "lift_cube/state/residual+bc/seed0");
  fs::remove(dependent + "/result.json");
  std::string err;
  const BenchSummary s = ResumeCapturingStderr(plan, out, &err);
  EXPECT_EQ(s.reused, 0);  // the base ran again for a checkpoint that this difftop reads
  EXPECT_EQ(s.ok, 2);
  EXPECT_EQ(s.failed, 0);
  EXPECT_THAT(err, HasSubstr("1 finished base cell will run again: its checkpoint is missing or unreadable"));
  EXPECT_NO_THROW(CheckpointReader{base});
}

TEST_F(ReliabilityTest, DemosIntoAnExistingFileThatFailsLeaveItByteIdentical) {
  const std::string out = Root("demos.h5");
  std::string err;
  ASSERT_EQ(RunMain({"demos", "--task", "lift_cube", "--episodes", "2", "--obs", "state", "--out", out}, &err), 0)
      << err;
  const std::string before = ReadFile(out);
  // A variant with num_points: 0 (keep every point): the cloud's size changes from step to step, which
  // fails in the middle of recording.
  std::string variant = ReadFile(RepoRoot() + "/tasks/configs/lift_cube.yaml");
  const std::size_t at = variant.find("num_points: 512");
  ASSERT_NE(at, std::string::npos);
  variant.replace(at, 15, "num_points: 0");
  const std::string task = WriteText(Root("lift_cube_all_points.yaml"), variant);
  EXPECT_NE(RunMain({"demos", "--task", task, "--episodes", "2", "--obs", "state,pointcloud", "--out", out}, &err), 0);
  EXPECT_EQ(ReadFile(out), before);
  EXPECT_TRUE(TempFiles(Path("")).empty());
}

TEST_F(ReliabilityTest, AWorkerKilledBySigkillIsRetriedOnceAndTheRetryRecorded) {
  const SuitePlan plan = PlanSuite(LoadSuiteConfig(Suite("oom", "[0, 1]")));
  RunnerOptions o = Options(Root("once"));
  o.executable = KillingWrapper(true);
  const BenchSummary s = RunBench(plan, o);
  EXPECT_EQ(s.ok, 2);
  const CellResult r = CellResultFromJson(ReadJsonFile(CellDir(o.out_dir, plan.cells[1].id) + "/result.json"));
  EXPECT_TRUE(r.ok()) << r.error;
  ASSERT_EQ(r.retries.size(), 1u);
  EXPECT_THAT(r.retries[0], HasSubstr("worker killed by signal 9"));
  const CellResult r0 = CellResultFromJson(ReadJsonFile(CellDir(o.out_dir, plan.cells[0].id) + "/result.json"));
  EXPECT_TRUE(r0.retries.empty());

  // Killed on every attempt: failed after one retry, with the signal; --resume runs it again.
  o.out_dir = Root("always");
  o.executable = KillingWrapper(false);
  const BenchSummary failed = RunBench(plan, o);
  EXPECT_EQ(failed.failed, 1);
  const CellResult k = CellResultFromJson(ReadJsonFile(CellDir(o.out_dir, plan.cells[1].id) + "/result.json"));
  EXPECT_EQ(k.signal, 9);
  EXPECT_EQ(k.retries.size(), 1u);
  EXPECT_THAT(k.error, HasSubstr("worker killed by signal 9"));
  EXPECT_TRUE(k.FailedBySignal());
  o.executable = DIFFTOP_EXECUTABLE;
  o.resume = true;
  const BenchSummary resumed = RunBench(plan, o);
  EXPECT_EQ(resumed.reused, 1);
  EXPECT_EQ(resumed.ok, 2);
}

TEST_F(ReliabilityTest, BenchExitsNonZeroWithFailedCellsAndSaysHowMany) {
  const std::string suite =
      Suite("fails", "[0]", "  - {name: bc_on_bc, policy: bc, base: bc, config: " + RepoRoot() +
                                "/tests/data/suites/bc_tiny.yaml}\n");
  std::string output;
  const int code = Shell(std::string(DIFFTOP_EXECUTABLE) + " bench --suite " + suite + " --out " + Root("out") +
                             " --workers 1 --quiet",
                         &output);
  EXPECT_EQ(code, kExitCellsFailed) << output;
  EXPECT_THAT(output, HasSubstr("difftop bench: 1 of 2 cells failed"));
}

TEST_F(ReliabilityTest, BadOutputsAndOptionsFailBeforeAnyWork) {
  std::string err;
  // A suite whose policy config is bad fails in the suite's complete check: nothing is recorded.
  const std::string bad = WriteText(Root("bc_bad.yaml"), "train: {steps: 10, step_size: 3}\n");
  const std::string suite = Suite("bad_policy", "[0]", "  - {name: broken, policy: bc, config: " + bad + "}\n");
  EXPECT_EQ(RunMain({"bench", "--suite", suite, "--out", Root("bad_out"), "--quiet"}, &err), 2);
  EXPECT_THAT(err, HasSubstr(bad + ":1:"));
  EXPECT_THAT(err, HasSubstr("unknown key 'step_size'"));
  EXPECT_FALSE(fs::exists(Root("bad_out")));
  // Negative counts and seeds name their flag.
  EXPECT_EQ(RunMain({"render", "--task", "lift_cube", "--seed", "-1", "--out", Root("views")}, &err), 2);
  EXPECT_THAT(err, HasSubstr("--seed: must be >= 0"));
  EXPECT_FALSE(fs::exists(Root("views")));
}

TEST_F(ReliabilityTest, EvalChecksItsOutputAndOptionsBeforeAnyEpisode) {
  const SuitePlan plan = PlanSuite(LoadSuiteConfig(Suite("eval", "[0]")));
  const std::string out = Root("out");
  ASSERT_EQ(RunBench(plan, Options(out)).ok, 1);
  const std::string checkpoint = CellDir(out, plan.cells[0].id) + "/checkpoint";
  std::string err;
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(RunMain({"eval", "--checkpoint", checkpoint, "--out", Root("missing/e.jsonl"), "--quiet"}, &err), 2);
  EXPECT_THAT(err, HasSubstr("--out: directory '" + Root("missing") + "' does not exist"));
  EXPECT_EQ(RunMain({"eval", "--checkpoint", checkpoint, "--stop-after-success", "-1", "--quiet"}, &err), 2);
  EXPECT_THAT(err, HasSubstr("--stop-after-success: must be >= 0"));
  // Neither ran an episode (50 of lift_cube would take far longer).
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0);
  EXPECT_FALSE(FileExists(checkpoint + "/episodes.jsonl"));
}

}  // namespace
}  // namespace difftop
