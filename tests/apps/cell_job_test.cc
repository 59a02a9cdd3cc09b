// The launchers other than local workers, without a Slurm: `difftop bench --cell` run cell by cell in
// level order gives the local run's bytes; a dependent before its base is an error that records nothing;
// a second job of a cell is refused; --status shows done / failed (with its log) / running / missing;
// --launcher slurm against a fake sbatch and squeue writes the arrays and their dependencies, and its
// scripts, run by hand task by task as Slurm would, give the local run's bytes; --resume submits only
// what is missing and is refused while earlier jobs are queued. scripts/slurm_test.sh (ctest label
// `slurm`) does the same on a real Slurm.
#include "apps/cell_job.h"

#include <fcntl.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "apps/runner.h"
#include "apps/slurm_launcher.h"
#include "core/errors.h"
#include "core/paths.h"
#include "tests/apps/apps_testing.h"

#ifndef DIFFTOP_EXECUTABLE
#error "tests/CMakeLists.txt defines DIFFTOP_EXECUTABLE (the difftop binary) for the apps tests"
#endif

namespace difftop {
namespace {

namespace fs = std::filesystem;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::Not;
using testing::Shell;
using testing::WriteText;

const char* const kAssembled[] = {"episodes.jsonl", "cells.jsonl", "table.md", "table.csv"};

// The launcher suite without its long cell: a base (bc), a dependent (residual+bc), a cell that fails
// on purpose (broken: bc takes no base) and a reference row.
std::string SuiteYaml() {
  const std::string data = RepoRoot() + "/tests/data/suites/";
  return "name: cells\ntasks: [{task: lift_cube}]\ndemos: 4\neval_episodes: 2\nvideos: 0\npolicies:\n"
         "  - {name: bc, config: " +
         data +
         "bc_tiny.yaml}\n"
         "  - {name: residual+bc, policy: residual, base: bc, config: " +
         data +
         "residual_tiny.yaml}\n"
         "  - {name: broken, policy: bc, base: bc, config: " +
         data +
         "bc_tiny.yaml}\n"
         "  - {name: noop}\n";
}

class CellJobTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(fs::temp_directory_path() / ("difftop_cell_job_test_" + std::to_string(::getpid())));
    fs::remove_all(*root_);
    fs::create_directories(*root_);
    suite_ = new std::string(WriteText(Root("cells.yaml"), SuiteYaml()));
    RunBench(Plan(), testing::QuietBenchOptions(Root("local"), 2));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
    delete suite_;
  }
  static std::string Root(const std::string& name) { return (*root_ / name).string(); }
  static SuitePlan Plan() { return PlanSuite(LoadSuiteConfig(*suite_)); }
  static CellJobOptions Options(const std::string& out) {
    CellJobOptions o;
    o.out_dir = out;
    o.executable = DIFFTOP_EXECUTABLE;
    o.progress = false;
    return o;
  }
  static void ExpectLocalBytes(const std::string& out) {
    for (const char* f : kAssembled)
      EXPECT_EQ(ReadFile(out + "/" + f), ReadFile(Root("local") + "/" + f)) << f;
  }
  static std::string Difftop() { return DIFFTOP_EXECUTABLE; }

  static fs::path* root_;
  static std::string* suite_;
};

fs::path* CellJobTest::root_ = nullptr;
std::string* CellJobTest::suite_ = nullptr;

TEST_F(CellJobTest, ListsCellsByDependencyLevel) {
  const SuitePlan plan = Plan();
  EXPECT_THAT(CellLevels(plan), ElementsAre(0, 1, 1, 0));
  EXPECT_THAT(ListCells(plan),
              ElementsAre("lift_cube/state/bc/seed0", "lift_cube/state/noop/seed0",
                          "lift_cube/state/residual+bc/seed0", "lift_cube/state/broken/seed0"));
  EXPECT_THAT(ListCells(plan, 1),
              ElementsAre("lift_cube/state/residual+bc/seed0", "lift_cube/state/broken/seed0"));
  EXPECT_TRUE(ListCells(plan, 2).empty());
  std::string output;
  ASSERT_EQ(Shell(Difftop() + " bench --suite " + *suite_ + " --list-cells --level 0", &output), 0) << output;
  EXPECT_EQ(output, "lift_cube/state/bc/seed0\nlift_cube/state/noop/seed0\n");
}

TEST_F(CellJobTest, CellJobsInLevelOrderGiveTheLocalRunsBytes) {
  const std::string out = Root("jobs");
  const SuitePlan plan = Plan();
  for (const std::string& id : ListCells(plan)) {
    const CellResult r = RunCellJob(plan, id, Options(out));
    EXPECT_EQ(r.ok(), id != "lift_cube/state/broken/seed0") << id << ": " << r.error;
  }
  ExpectLocalBytes(out);
  EXPECT_EQ(ReadFile(out + "/suite.yaml"), ReadFile(Root("local") + "/suite.yaml"));
  // A finished cell is kept, not run again.
  const std::string result = CellDir(out, "lift_cube/state/bc/seed0") + "/result.json";
  const std::string before = ReadFile(result);
  const auto mtime = fs::last_write_time(result);
  EXPECT_TRUE(RunCellJob(plan, "lift_cube/state/bc/seed0", Options(out)).ok());
  EXPECT_EQ(ReadFile(result), before);
  EXPECT_EQ(fs::last_write_time(result), mtime);
  // The CLI: a failed cell exits 3 and says why.
  std::string output;
  EXPECT_EQ(Shell(Difftop() + " bench --suite " + *suite_ + " --out " + out +
                      " --cell lift_cube/state/broken/seed0",
                  &output),
            3);
  EXPECT_THAT(output, HasSubstr("lift_cube/state/broken/seed0: failed: training: --base: bc trains from"));
  // The resolved suite plans the same cells again (the Slurm tasks read it).
  const SuitePlan again = PlanSuite(LoadSuiteConfig(out + "/suite.yaml"));
  ASSERT_EQ(again.cells.size(), plan.cells.size());
  for (std::size_t i = 0; i < plan.cells.size(); ++i)
    EXPECT_EQ(again.cells[i].fingerprint, plan.cells[i].fingerprint);
}

TEST_F(CellJobTest, ADependentBeforeItsBaseIsAnErrorAndRecordsNothing) {
  const std::string out = Root("early");
  EXPECT_THROW(
      {
        try {
          RunCellJob(Plan(), "lift_cube/state/residual+bc/seed0", Options(out));
        } catch (const std::runtime_error& e) {
          EXPECT_THAT(e.what(),
                      HasSubstr("its base cell lift_cube/state/bc/seed0 has no result yet: run it first"));
          throw;
        }
      },
      std::runtime_error);
  EXPECT_FALSE(FileExists(CellDir(out, "lift_cube/state/residual+bc/seed0") + "/result.json"));
  std::string output;
  EXPECT_EQ(
      Shell(Difftop() + " bench --suite " + *suite_ + " --out " + out + " --cell lift_cube/state/nope/seed0",
            &output),
      2);
  EXPECT_THAT(output, HasSubstr("--cell: no cell 'lift_cube/state/nope/seed0' in suite cells (`difftop bench "
                                "--suite <S> --list-cells` lists its 4 cells)"));
}

TEST_F(CellJobTest, ASecondJobOfACellIsRefusedAndStatusShowsItRunning) {
  const std::string out = Root("busy");
  const SuitePlan plan = Plan();
  RunCellJob(plan, "lift_cube/state/noop/seed0", Options(out));
  const std::string lock = out + "/.locks/lift_cube%state%bc%seed0.lock";
  const int fd = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::flock(fd, LOCK_EX | LOCK_NB), 0);
  try {
    RunCellJob(plan, "lift_cube/state/bc/seed0", Options(out));
    ADD_FAILURE() << "a second job of the cell ran";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("cell lift_cube/state/bc/seed0 is being run by another job"));
  }
  const std::string status = FormatStatus(plan, out, CellStates(plan, out));
  ::close(fd);
  EXPECT_THAT(status, HasSubstr("4 cells: 1 done, 0 failed, 1 running, 0 pending, 2 missing"));
  EXPECT_THAT(status, HasSubstr("\nrunning  lift_cube/state/bc/seed0\n"));
  EXPECT_THAT(status, HasSubstr("\nmissing  lift_cube/state/broken/seed0\n"));
  EXPECT_THAT(FormatStatus(plan, out, CellStates(plan, out)), HasSubstr("0 running, 0 pending, 3 missing"));
}

TEST_F(CellJobTest, StatusShowsTheFailedCellWithItsErrorAndLog) {
  std::string output;
  ASSERT_EQ(Shell(Difftop() + " bench --out " + Root("local") + " --status", &output), 0) << output;
  EXPECT_THAT(output, HasSubstr("suite cells in " + Root("local") +
                                ": 4 cells: 3 done, 1 failed, 0 running, 0 pending, 0 missing"));
  EXPECT_THAT(output, HasSubstr("\nfailed   lift_cube/state/broken/seed0: training: --base: bc trains from "
                                "demonstrations alone and takes no base policy\n"));
  EXPECT_THAT(output, HasSubstr("         log " + CellDir(Root("local"), "lift_cube/state/broken/seed0") +
                                "/log.txt\n"));
  EXPECT_THAT(output, Not(HasSubstr("lift_cube/state/bc/seed0")));  // done cells are only counted
  EXPECT_EQ(Shell(Difftop() + " bench --out " + Root("nowhere") + " --status", &output), 2);
  EXPECT_THAT(output, HasSubstr("no suite.yaml: is this the output directory of `difftop bench`?"));
}

TEST_F(CellJobTest, LauncherOptionsAreCheckedAtTheirFlag) {
  std::string output;
  const std::string bench = Difftop() + " bench --suite " + *suite_ + " --out " + Root("opts");
  EXPECT_EQ(Shell(bench + " --launcher slurm --workers 2", &output), 2);
  EXPECT_THAT(output, HasSubstr("--workers: not with --launcher slurm"));
  EXPECT_EQ(Shell(bench + " --partition cpu", &output), 2);
  EXPECT_THAT(output, HasSubstr("--partition: only with --launcher slurm"));
  EXPECT_EQ(Shell(bench + " --launcher pbs", &output), 2);
  EXPECT_THAT(output, HasSubstr("--launcher: must be local or slurm, not 'pbs'"));
  EXPECT_EQ(Shell(bench + " --launcher slurm --cpus-per-task 0", &output), 2);
  EXPECT_THAT(output, HasSubstr("--cpus-per-task: must be in [1, 64]"));
  EXPECT_FALSE(fs::exists(Root("opts") + "/slurm"));
}

// A fake sbatch (records its arguments, prints job ids from 101) and squeue (prints <dir>/queue).
SlurmOptions FakeSlurm(const std::string& dir) {
  fs::create_directories(dir);
  WriteText(dir + "/sbatch", "#!/bin/sh\nn=$(( $(cat " + dir +
                                 "/counter 2>/dev/null || echo 100) + 1 ))\necho $n > " + dir +
                                 "/counter\necho \"$*\" >> " + dir + "/args\necho $n\n");
  WriteText(dir + "/squeue", "#!/bin/sh\ncat " + dir + "/queue 2>/dev/null\nexit 0\n");
  fs::permissions(dir + "/sbatch", fs::perms::owner_all);
  fs::permissions(dir + "/squeue", fs::perms::owner_all);
  SlurmOptions o;
  o.sbatch = dir + "/sbatch";
  o.squeue = dir + "/squeue";
  o.executable = DIFFTOP_EXECUTABLE;
  o.progress = false;
  return o;
}

// Runs every task of a submitted array script as Slurm would (SLURM_ARRAY_TASK_ID = 0..n-1).
void RunArrayByHand(const std::string& script, int tasks) {
  for (int k = 0; k < tasks; ++k) {
    std::string output;
    const int rc = Shell("SLURM_ARRAY_TASK_ID=" + std::to_string(k) + " bash " + script, &output);
    EXPECT_TRUE(rc == 0 || rc == 3) << script << " task " << k << ": " << output;
  }
}

TEST_F(CellJobTest, SlurmArraysWithTheirDependenciesAndScriptsThatGiveTheLocalBytes) {
  const std::string out = Root("slurm");
  SlurmOptions o = FakeSlurm(Root("fake"));
  o.partition = "cpu";
  o.time = "1:00:00";
  o.mem = "2G";
  o.cpus_per_task = 2;
  o.array_parallelism = 3;
  o.sbatch_args = {"--account=robots"};
  const SlurmSubmission s = SubmitToSlurm(Plan(), out, o);
  EXPECT_EQ(s.to_run, 4);
  EXPECT_EQ(s.demos, 1);
  EXPECT_THAT(s.job_ids, ElementsAre("101", "102", "103"));
  EXPECT_EQ(ReadFile(Root("fake") + "/args"), "--parsable --account=robots " + out +
                                                  "/slurm/s1-demos.sh\n"
                                                  "--parsable --account=robots --dependency=afterany:101 " +
                                                  out +
                                                  "/slurm/s1-level0.sh\n"
                                                  "--parsable --account=robots --dependency=afterany:102 " +
                                                  out + "/slurm/s1-level1.sh\n");
  const std::string level0 = ReadFile(out + "/slurm/s1-level0.sh");
  for (const std::string& line : std::vector<std::string>{
           "#SBATCH --array=0-1%3\n", "#SBATCH --cpus-per-task=2\n", "#SBATCH --partition='cpu'\n",
           "#SBATCH --time='1:00:00'\n", "#SBATCH --mem='2G'\n",
           "#SBATCH --output='" + out + "/slurm/logs/s1-level0_%A_%a.out'\n"}) {
    EXPECT_THAT(level0, HasSubstr(line));
  }
  EXPECT_THAT(level0, HasSubstr(" bench --suite '" + out + "/suite.yaml' --out '" + out +
                                "' --cell \"$item\" --threads 2\n"));
  EXPECT_EQ(ReadFile(out + "/slurm/s1-level0.txt"), "lift_cube/state/bc/seed0\nlift_cube/state/noop/seed0\n");
  EXPECT_EQ(ReadFile(out + "/slurm/s1-demos.txt"), "lift_cube/state\n");
  // The tasks, in dependency order, give the local run's bytes.
  RunArrayByHand(out + "/slurm/s1-demos.sh", 1);
  RunArrayByHand(out + "/slurm/s1-level0.sh", 2);
  RunArrayByHand(out + "/slurm/s1-level1.sh", 2);
  ExpectLocalBytes(out);

  // A lost cell: refused without --resume, and while earlier jobs are queued; then only it is submitted.
  fs::remove(CellDir(out, "lift_cube/state/residual+bc/seed0") + "/result.json");
  EXPECT_THROW(SubmitToSlurm(Plan(), out, o), ConfigError);
  o.resume = true;
  WriteText(Root("fake") + "/queue", "103_0|PENDING|Dependency\n");
  try {
    SubmitToSlurm(Plan(), out, o);
    ADD_FAILURE() << "submitted while jobs are queued";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("jobs 103 of an earlier submission are still queued or running"));
    EXPECT_THAT(e.what(), HasSubstr("scancel 103"));
  }
  std::string note;
  const std::vector<EngineCellInfo> info = SlurmCellInfo(Plan(), out, o.squeue, &note);
  const std::string status = FormatStatus(Plan(), out, CellStates(Plan(), out, info));
  EXPECT_THAT(
      status,
      HasSubstr("\npending  lift_cube/state/residual+bc/seed0: Slurm job 103_0 PENDING (Dependency)\n"));
  fs::remove(Root("fake") + "/queue");
  const std::string missing =
      FormatStatus(Plan(), out, CellStates(Plan(), out, SlurmCellInfo(Plan(), out, o.squeue, &note)));
  EXPECT_THAT(missing,
              HasSubstr("\nmissing  lift_cube/state/residual+bc/seed0: its Slurm task 103_0 left the queue "
                        "without a result"));
  const SlurmSubmission again = SubmitToSlurm(Plan(), out, o);
  EXPECT_EQ(again.to_run, 1);
  EXPECT_EQ(again.demos, 0);  // cached
  EXPECT_THAT(again.job_ids, ElementsAre("104"));
  EXPECT_EQ(ReadFile(out + "/slurm/s2-level1.txt"), "lift_cube/state/residual+bc/seed0\n");
  EXPECT_THAT(ReadFile(Root("fake") + "/args"),
              HasSubstr("--parsable --account=robots " + out + "/slurm/s2-level1.sh\n"));
  EXPECT_THAT(ReadFile(out + "/cells.jsonl"), HasSubstr("\"status\":\"pending\""));
  RunArrayByHand(out + "/slurm/s2-level1.sh", 1);
  ExpectLocalBytes(out);
  EXPECT_EQ(SubmitToSlurm(Plan(), out, o).to_run, 0);
}

TEST_F(CellJobTest, AWorkerKilledTwiceIsRecordedBySignalAndRunAgainLater) {
  const std::string out = Root("killed");
  // A difftop whose `bench-cell` of the noop cell dies by SIGKILL before running, every time.
  const std::string wrapper =
      WriteText(Root("kill_noop.sh"),
                "#!/bin/sh\ncase \"$*\" in *noop*) kill -9 $$ ;; esac\nexec " + Difftop() + " \"$@\"\n");
  fs::permissions(wrapper, fs::perms::owner_all);
  CellJobOptions o = Options(out);
  o.executable = wrapper;
  const SuitePlan plan = Plan();
  const CellResult r = RunCellJob(plan, "lift_cube/state/noop/seed0", o);
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.signal, 9);
  ASSERT_EQ(r.retries.size(), 1u);
  EXPECT_THAT(r.retries[0], HasSubstr("worker killed by signal 9"));
  EXPECT_TRUE(r.FailedBySignal());
  const std::vector<bool> run = CellsToRun(plan, out, ReadFinishedResults(plan, out));
  EXPECT_TRUE(run[3]);  // the noop cell: a signal is not a result
  EXPECT_TRUE(RunCellJob(plan, "lift_cube/state/noop/seed0", Options(out)).ok());
  EXPECT_FALSE(CellsToRun(plan, out, ReadFinishedResults(plan, out))[3]);
}

TEST_F(CellJobTest, ReportSaysHowManyCellsAreMissing) {
  const std::string out = Root("partial");
  RunCellJob(Plan(), "lift_cube/state/bc/seed0", Options(out));
  std::string output;
  ASSERT_EQ(Shell(Difftop() + " report " + out, &output), 0) << output;
  EXPECT_THAT(output, HasSubstr("3 of 4 cells have no result yet: the tables are partial"));
  ASSERT_EQ(Shell(Difftop() + " report " + Root("local"), &output), 0) << output;
  EXPECT_THAT(output, Not(HasSubstr("no result yet")));
}

}  // namespace
}  // namespace difftop
