// RL suites (apps/suite.h, apps/rl_cell.h, apps/rl_report.h): parsing and the located validation errors of
// the planner; a tiny RL bench on reach end to end (cells are `difftop rl` runs, the final evaluation on
// test seeds, the report); a bench killed in the middle of an RL cell and resumed continues that cell's
// run and gives the uninterrupted run's log and test episodes; the report's return-at-step table, final
// test return and intervals against values computed by hand; the shipped RL suites plan (difftop_rl once
// RlAgentKinds() offers it).
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include "apps/cell_job.h"
#include "apps/report.h"
#include "apps/rl_cell.h"
#include "apps/rl_report.h"
#include "apps/runner.h"
#include "apps/slurm_launcher.h"
#include "apps/suite.h"
#include "core/errors.h"
#include "core/format.h"
#include "core/json_io.h"
#include "core/paths.h"
#include "rl/rl_config.h"
#include "tasks/registry.h"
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
using testing::QuietBenchOptions;
using testing::Shell;

std::string SuiteFile() { return RepoRoot() + "/tests/data/suites/inline_rl.yaml"; }
SuitePlan Plan(const std::string& yaml) { return testing::PlanSuiteText(yaml, SuiteFile()); }
std::string PlanError(const std::string& yaml) { return testing::PlanSuiteError(yaml, SuiteFile()); }

// Tiny networks and loop (the sizes of tests/apps/rl_command_test.cc): reach's 40-step episodes.
const char kTinySet[] =
    "set: [rl.model.encoder.latent_dim=8, 'rl.model.encoder.state.hidden_dims=[16]', rl.model.mlp_dim=16, "
    "rl.model.horizon=3, rl.planner.iterations=2, rl.planner.num_samples=16, rl.planner.num_elites=4, "
    "rl.train.batch_size=8, rl.loop.seed_steps=40, rl.loop.eval_every=40, rl.loop.eval_episodes=1, "
    "rl.loop.checkpoint_every=40]\n";

std::string TinySuite(const std::string& seeds, int steps) {
  return "name: tiny_rl\nrl: {report_steps: [40, 80]}\ntasks:\n  - {task: reach}\nseeds: " + seeds +
         "\neval_episodes: 2\n" + kTinySet + "policies:\n  - {name: tdmpc, steps: " + std::to_string(steps) +
         "}\n";
}

class RlSuiteDirs : public testing::ScratchDirTest {
 protected:
  std::string Root(const std::string& name) const { return Path(name); }
};

TEST(RlSuiteTest, ExpandsIntoDifftopRlCellsOnTestSeeds) {
  const SuitePlan plan = Plan(
      "name: r\nrl: {report_steps: [40]}\ntasks:\n  - {task: reach, steps: {tdmpc: 120}, set: "
      "[rl.loop.action_repeat=4, task.horizon_steps=48]}\n  - {task: cartpole_swingup}\nseeds: [0, 3]\n" +
      std::string(kTinySet) + "policies:\n  - {name: tdmpc, steps: 80, set: [rl.train.tau=0.02]}\n");
  ASSERT_EQ(plan.cells.size(), 4u);
  EXPECT_TRUE(plan.demos.empty());  // RL cells record no demonstrations
  const CellSpec& c = plan.cells[0];
  EXPECT_EQ(c.id, "reach/state/tdmpc/seed0");
  EXPECT_EQ(plan.cells[1].id, "reach/state/tdmpc/seed3");
  EXPECT_EQ(plan.cells[2].id, "cartpole_swingup/state/tdmpc/seed0");
  EXPECT_TRUE(c.is_rl());
  EXPECT_EQ(c.policy_kind, "tdmpc");
  EXPECT_EQ(c.policy_config, RepoRoot() + "/rl/configs/tdmpc.yaml");  // the agent's default config
  EXPECT_EQ(*c.steps, 120);                                           // the task's steps win
  EXPECT_EQ(*plan.cells[2].steps, 80);
  // Overrides: the entry's, the task's, then the suite's.
  ASSERT_GE(c.set.size(), 3u);
  EXPECT_EQ(c.set[0], "rl.train.tau=0.02");
  EXPECT_EQ(c.set[1], "rl.loop.action_repeat=4");
  EXPECT_EQ(c.set[2], "task.horizon_steps=48");
  EXPECT_EQ(plan.tasks[0].horizon_steps, 48);
  // The final evaluation: the first test seeds (default 10).
  EXPECT_EQ(c.eval_split, EvalSplit::kTest);
  EXPECT_EQ(c.eval_seed_start, plan.tasks[0].eval.seed_start);
  EXPECT_EQ(c.eval_episodes, 10);
  // The cell runs `difftop rl` with exactly these.
  const std::vector<std::string> args = RlCellArgs("/o", c, 2, true, false);
  const std::string joined = Join(args, " ");
  EXPECT_THAT(joined, HasSubstr("--agent tdmpc --obs state --steps 120 --seed 0"));
  EXPECT_THAT(
      joined,
      HasSubstr("--out /o/cells/reach/state/tdmpc/seed0/checkpoint --threads 2 --final-eval-episodes 10"));
  EXPECT_THAT(joined, HasSubstr("--set rl.loop.action_repeat=4"));
  EXPECT_EQ(args.back(), "--quiet");
  EXPECT_EQ(args[args.size() - 2], "--resume");
  // Fingerprints follow the inputs: another seed, other steps or another override change them.
  EXPECT_NE(plan.cells[0].fingerprint, plan.cells[1].fingerprint);
  const SuitePlan again = Plan(
      "name: r\nrl: {report_steps: [40]}\ntasks:\n  - {task: reach, steps: {tdmpc: 120}, set: "
      "[rl.loop.action_repeat=4, task.horizon_steps=48]}\n  - {task: cartpole_swingup}\nseeds: [0, 3]\n" +
      std::string(kTinySet) + "policies:\n  - {name: tdmpc, steps: 160, set: [rl.train.tau=0.03]}\n");
  EXPECT_NE(again.cells[0].fingerprint, c.fingerprint);              // the entry's set
  EXPECT_NE(again.cells[2].fingerprint, plan.cells[2].fingerprint);  // steps and set
  // The resolved config enters the fingerprint, not the overrides' text: one the suite's `set` overrides
  // again (rl.loop.eval_episodes=1) changes nothing.
  const SuitePlan shadowed = Plan(
      "name: r\nrl: {report_steps: [40]}\ntasks:\n  - {task: reach, steps: {tdmpc: 120}, set: "
      "[rl.loop.action_repeat=4, task.horizon_steps=48]}\n  - {task: cartpole_swingup}\nseeds: [0, 3]\n" +
      std::string(kTinySet) +
      "policies:\n  - {name: tdmpc, steps: 80, set: [rl.train.tau=0.02, rl.loop.eval_episodes=7]}\n");
  EXPECT_EQ(shadowed.cells[0].fingerprint, c.fingerprint);
}

// A DiffTOP-RL cell's fingerprint is the config its run resolves (CompleteRlConfig): offsets left out are
// the action repeat's, so stating the derived values changes nothing and another action repeat does.
TEST(RlSuiteTest, DifftopRlFingerprintsAreOfTheResolvedConfig) {
  auto fingerprint = [](const std::string& set) {
    return Plan("name: r\nrl: {report_steps: [40]}\ntasks: [{task: cartpole_swingup}]\nseeds: [0]\n" +
                std::string(kTinySet) + "policies:\n  - {name: difftop_rl, steps: 80, set: [" + set + "]}\n")
        .cells.at(0)
        .fingerprint;
  };
  const std::string derived = fingerprint("rl.loop.action_repeat=8");
  EXPECT_EQ(derived, fingerprint("rl.loop.action_repeat=8, rl.difftop.residual.reward_offset=8.0, "
                                 "rl.difftop.residual.value_offset=800.0"));
  EXPECT_NE(derived, fingerprint("rl.loop.action_repeat=8, rl.difftop.residual.reward_offset=2.0"));
  EXPECT_NE(derived, fingerprint("rl.loop.action_repeat=4"));
}

TEST(RlSuiteTest, MistakesAreLocatedBeforeAnyWork) {
  const std::string head = "name: r\nrl: {report_steps: [40]}\n";
  const std::string tiny = kTinySet;
  auto error = [&](const std::string& body) { return PlanError(head + body); };
  EXPECT_THAT(error("tasks: [{task: reach}]\npolicies:\n  - {name: sac, steps: 80}\n"),
              HasSubstr("inline_rl.yaml:5:5: policies[0] (sac): unknown RL agent 'sac' (agents: " +
                        Join(RlAgentKinds())));
  EXPECT_THAT(
      error("tasks: [{task: reach}]\nobservations: [pointcloud]\npolicies:\n  - {name: tdmpc, steps: 80}\n"),
      HasSubstr("observation mode 'pointcloud' is not an RL mode"));
  EXPECT_THAT(error("tasks:\n  - task: reach\n    set: ['task.observations=[state]']\nobservations: [rgb]\n"
                    "policies:\n  - {name: tdmpc, steps: 80}\n"),
              HasSubstr("task 'reach' does not offer observation mode 'rgb' (it offers: state)"));
  EXPECT_THAT(error("tasks: [{task: no_such_task}]\npolicies:\n  - {name: tdmpc, steps: 80}\n"),
              HasSubstr("inline_rl.yaml:3:9: tasks[0].task: unknown task 'no_such_task'"));
  EXPECT_THAT(error("tasks: [{task: reach}]\npolicies:\n  - {name: tdmpc}\n"),
              HasSubstr("policies[0] (tdmpc): no environment steps"));
  EXPECT_THAT(error("tasks: [{task: reach}]\ndemos: 10\npolicies:\n  - {name: tdmpc, steps: 80}\n"),
              HasSubstr("demos: not a key of an RL suite"));
  EXPECT_THAT(
      error("tasks: [{task: reach}]\npolicies:\n  - {name: tdmpc, steps: 80}\n  - {name: t2, policy: tdmpc, "
            "base: tdmpc, steps: 80}\n"),
      HasSubstr("policies[1] (t2).base: not a key of an RL suite"));
  EXPECT_THAT(
      error("tasks: [{task: reach}]\npolicies:\n  - {name: tdmpc, steps: 80, set: [task.horizon_steps=8]}\n"),
      HasSubstr("is not an RL-config override"));
  EXPECT_THAT(
      error("tasks: [{task: reach}]\npolicies:\n  - {name: tdmpc, steps: 80, set: [rl.loop.nope=1]}\n"),
      HasSubstr("the RL config does not load"));
  // A difftop section for TD-MPC (which would ignore it) is refused at the entry, as `difftop rl` does.
  EXPECT_THAT(error("tasks: [{task: reach}]\npolicies:\n  - {name: tdmpc, steps: 80, set: [rl.difftop.pg_coef=0.5]}\n"),
              HasSubstr("inline_rl.yaml:5:5: tasks[0] (reach), policies[0] (tdmpc): its RL config (with the overrides) "
                        "has a `difftop` section, which only the difftop_rl agent uses"));
  EXPECT_THAT(
      error("tasks: [{task: reach}]\npolicies:\n  - {name: tdmpc, steps: 80, config: missing.yaml}\n"),
      HasSubstr("policies[0].config: file 'missing.yaml' not found"));
  EXPECT_THAT(error("tasks: [{task: reach, steps: {sac: 10}}]\npolicies:\n  - {name: tdmpc, steps: 80}\n"),
              HasSubstr("tasks[0] (reach).steps: 'sac' names no agent entry"));
  EXPECT_THAT(
      error("tasks: [{task: reach}]\neval_episodes: 100000\npolicies:\n  - {name: tdmpc, steps: 80}\n"),
      HasSubstr("test seeds (its `eval` split"));
  EXPECT_THAT(error("tasks: [{task: reach}]\npolicies:\n  - {name: tdmpc, steps: 80, set: "
                    "[rl.loop.eval_episodes=100000]}\n"),
              HasSubstr("validation seeds of task 'reach' (set rl.loop.eval_episodes)"));
  // A report step that no evaluation falls on (the default config evaluates every 2000 steps).
  EXPECT_THAT(
      PlanError("name: r\nrl: {report_steps: [3000]}\ntasks: [{task: reach}]\npolicies:\n  - {name: tdmpc, "
                "steps: 4000}\n"),
      HasSubstr("inline_rl.yaml:2:5: rl.report_steps: 3000 is not a multiple of loop.eval_every (2000)"));
  EXPECT_THAT(PlanError("name: r\nrl: {report_steps: [40, 40]}\ntasks: [{task: reach}]\n" + tiny +
                        "policies:\n  - {name: tdmpc, steps: 80}\n"),
              HasSubstr("ascending without repeats"));
  // --set rl.* of an imitation suite, and a task's own `set` there, are refused too.
  EXPECT_THAT(
      PlanError(
          "name: i\ntasks: [{task: lift_cube, set: [task.horizon_steps=8]}]\npolicies: [{name: noop}]\n"),
      HasSubstr("a task's own overrides are a key of RL suites"));
  EXPECT_THAT(
      PlanError(
          "name: i\ntasks: [{task: lift_cube}]\nset: [rl.loop.seed_steps=1]\npolicies: [{name: noop}]\n"),
      HasSubstr("rl.loop.seed_steps=1"));
  EXPECT_THAT(error("tasks: [{task: reach}]\nset: [policy.x=1]\npolicies:\n  - {name: tdmpc, steps: 80}\n"),
              HasSubstr("policy.x=1"));
}

// The options `difftop rl` gained for the suites: --set rl.* changes the RL config (recorded in
// config.yaml), --final-eval-episodes evaluates on test seeds; bad values are errors at their flag.
TEST_F(RlSuiteDirs, DifftopRlTakesRlOverridesAndAFinalTestEvaluation) {
  const std::string out = Root("run");
  std::vector<std::string> args = {
      "rl", "--task", "reach", "--steps", "40", "--out", out, "--quiet", "--final-eval-episodes", "3"};
  for (const char* o : {"rl.model.encoder.latent_dim=8", "rl.model.mlp_dim=16", "rl.model.horizon=3",
                        "rl.planner.iterations=2", "rl.planner.num_samples=16", "rl.planner.num_elites=4",
                        "rl.train.batch_size=8", "rl.loop.seed_steps=40", "rl.loop.eval_episodes=1"}) {
    args.push_back("--set");
    args.push_back(o);
  }
  std::string err;
  ASSERT_EQ(testing::RunMain(args, &err), 0) << err;
  EXPECT_THAT(ReadFile(out + "/config.yaml"), HasSubstr("mlp_dim: 16"));
  const Json eval = ReadJsonFile(RlEvalPath(out));
  ASSERT_EQ(eval.at("episodes").size(), 3u);
  EXPECT_EQ(eval.at("episodes")[2].at("seed"), LoadTaskConfig("reach").eval.seed_start + 2);
  double sum = 0.0;
  for (const Json& e : eval.at("episodes")) sum += e.at("return").get<double>();
  EXPECT_NEAR(eval.at("mean_return").get<double>(), sum / 3.0, 1e-12);
  EXPECT_EQ(testing::RunMain({"rl", "--task", "reach", "--steps", "40", "--out", Root("bad"), "--quiet",
                              "--final-eval-episodes", "100000000"},
                             &err),
            2);
  EXPECT_THAT(err, HasSubstr("--final-eval-episodes: must be in [0, "));
  EXPECT_EQ(testing::RunMain({"rl", "--task", "reach", "--steps", "40", "--out", Root("bad"), "--quiet",
                              "--set", "rl.loop.nope=1"},
                             &err),
            2);
  EXPECT_THAT(err, HasSubstr("--set rl.loop.nope=1"));
}

// The shipped RL suites plan: cells task x agent x seed, from states, 10 test episodes; rl_ablations'
// tdmpc and difftop_rl cells are rl's (the same fingerprints: one run's cells serve both), its three
// ablation entries are difftop_rl with their configs' one switch each. The cells committed in results/
// carry the fingerprints the suites plan today, so `--resume` on them keeps them (a config key added
// with a default written out would change every fingerprint and redo the suites).
TEST(RlSuiteTest, ShippedRlSuitesPlan) {
  std::map<std::string, std::size_t> expected = {{"rl", 5 * 2 * 5}, {"rl_quick", 1 * 2 * 2}, {"rl_ablations", 2 * 5 * 5}};
  std::map<std::string, SuitePlan> plans;
  for (const auto& [name, cells] : expected) {
    SuiteConfig suite = LoadSuiteConfig(name);
    ASSERT_TRUE(suite.is_rl()) << name;
    const SuitePlan& plan = plans.emplace(name, PlanSuite(suite)).first->second;
    EXPECT_EQ(plan.cells.size(), cells) << name;
    int committed = 0;
    for (const CellSpec& c : plan.cells) {
      EXPECT_TRUE(c.is_rl());
      EXPECT_EQ(c.obs, "state");
      EXPECT_EQ(c.eval_episodes, 10);
      const std::string result = RepoRoot() + "/results/" + name + "/cells/" + c.id + "/result.json";
      if (!FileExists(result)) continue;
      ++committed;
      EXPECT_EQ(ReadJsonFile(result).at("fingerprint").get<std::string>(), c.fingerprint) << result;
    }
    if (name != "rl_quick") EXPECT_GT(committed, 0) << name << ": no committed cells to compare";
  }
  std::map<std::string, std::string> rl_fingerprints;
  for (const CellSpec& c : plans.at("rl").cells) rl_fingerprints[c.id] = c.fingerprint;
  int shared = 0;
  for (const CellSpec& c : plans.at("rl_ablations").cells) {
    if (c.policy == "tdmpc" || c.policy == "difftop_rl") {
      ASSERT_TRUE(rl_fingerprints.count(c.id)) << c.id;
      EXPECT_EQ(c.fingerprint, rl_fingerprints.at(c.id)) << c.id;
      ++shared;
    } else {
      EXPECT_FALSE(rl_fingerprints.count(c.id)) << c.id;
    }
  }
  EXPECT_EQ(shared, 2 * 2 * 5);
}

// The lines of a log without its wall-clock fields.
std::vector<std::string> LogWithoutTimes(const std::string& path) {
  std::vector<std::string> out;
  for (Json l : ReadJsonLines(path)) {
    EraseKeys(&l, {"wall_s", "act_ms", "update_ms"});
    out.push_back(DumpJson(l));
  }
  return out;
}
std::vector<std::string> EpisodesWithoutTimes(const std::string& eval_json) {
  std::vector<std::string> out;
  const Json eval = ReadJsonFile(eval_json);  // a named object: a range-for over a temporary's member
  for (const Json& e : eval.at("episodes")) out.push_back(DumpJson(e));  // reads freed memory (ASan)
  return out;
}

TEST_F(RlSuiteDirs, ATinyRlBenchRunsEndToEnd) {
  const SuitePlan plan = Plan(TinySuite("[0, 1]", 80));
  const std::string out = Root("bench");
  const BenchSummary s = RunBench(plan, QuietBenchOptions(out, 2));
  EXPECT_EQ(s.ok, 2);
  for (const char* f : {"suite.yaml", "episodes.jsonl", "cells.jsonl", "timing.json", "timing.md", "table.md",
                        "table.csv", "curves/rl_curves.csv", "curves/rl_reach_state.png"}) {
    EXPECT_TRUE(fs::exists(out + "/" + f)) << f;
  }
  std::vector<double> test_means;
  for (const CellSpec& c : plan.cells) {
    const std::string run = RlRunDir(out, c.id);
    for (const char* f : {"train_log.jsonl", "checkpoint.h5", "config.yaml", "task.yaml", "eval.json"})
      EXPECT_TRUE(fs::exists(run + "/" + f)) << c.id << " " << f;
    // The final evaluation: the final agent on the first test seeds, as the cell's episodes.
    const Json eval = ReadJsonFile(RlEvalPath(run));
    EXPECT_EQ(eval.at("split"), "test");
    EXPECT_EQ(eval.at("env_step"), 80);
    ASSERT_EQ(eval.at("episodes").size(), 2u);
    EXPECT_EQ(eval.at("episodes")[0].at("seed"), plan.tasks[0].eval.seed_start);
    EXPECT_EQ(eval.at("episodes")[1].at("seed"), plan.tasks[0].eval.seed_start + 1);
    EXPECT_EQ(eval.at("episodes")[0].at("length"), 40);
    const CellResult r = CellResultFromJson(ReadJsonFile(CellDir(out, c.id) + "/result.json"));
    ASSERT_TRUE(r.ok()) << r.error;
    ASSERT_EQ(r.episodes.size(), 2u);
    EXPECT_DOUBLE_EQ(r.episodes[0].metrics.at("return"), eval.at("episodes")[0].at("return").get<double>());
    EXPECT_EQ(r.train.steps, 80);
    test_means.push_back(eval.at("mean_return").get<double>());
  }
  // The table's final test return: the mean of the two seeds' means, with the t-interval of n = 2.
  const std::string md = ReadFile(out + "/table.md");
  EXPECT_THAT(md, HasSubstr("# Results of RL suite `tiny_rl`"));
  EXPECT_THAT(md, HasSubstr("final return (test)"));
  EXPECT_THAT(md, HasSubstr("return @ 40 (validation)"));
  EXPECT_THAT(md, HasSubstr("the only test-seed numbers"));
  const SeedStats want = MeanAndTInterval(test_means);
  EXPECT_THAT(md, HasSubstr(FormatFixed(want.mean, 1) + " [" + FormatFixed(want.ci.lo, 1) + ", " +
                            FormatFixed(want.ci.hi, 1) + "] (2 seeds)"));
  // 1 and 2 workers, like the imitation runner: the same episodes.
  const BenchSummary one = RunBench(plan, QuietBenchOptions(Root("bench1"), 1));
  EXPECT_EQ(one.ok, 2);
  EXPECT_EQ(ReadFile(Root("bench1") + "/episodes.jsonl"), ReadFile(out + "/episodes.jsonl"));
  // --cell and --status work on RL cells.
  const std::string cells = ReadFile(out + "/cells.jsonl");
  EXPECT_THAT(cells, HasSubstr("\"status\":\"ok\""));
}

TEST_F(RlSuiteDirs, ABenchKilledInsideAnRlCellResumesThatRun) {
  const SuitePlan plan = Plan(TinySuite("[0]", 400));
  const std::string& id = plan.cells[0].id;
  const std::string straight = Root("straight"), killed = Root("killed");
  ASSERT_EQ(RunBench(plan, QuietBenchOptions(straight, 1)).ok, 1);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    try {
      RunBench(plan, QuietBenchOptions(killed, 1));
    } catch (...) {
    }
    ::_exit(0);
  }
  // SIGKILL the runner (its worker dies with it) once the cell's run has written a checkpoint.
  const std::string checkpoint = RlRunDir(killed, id) + "/checkpoint.h5";
  const auto t0 = std::chrono::steady_clock::now();
  while (!fs::exists(checkpoint) && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ::kill(pid, SIGKILL);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(fs::exists(checkpoint));
  ASSERT_FALSE(fs::exists(CellDir(killed, id) + "/result.json")) << "the cell finished before the kill";
  const int64_t at_kill = ReadJsonLines(RlRunDir(killed, id) + "/train_log.jsonl").size();
  EXPECT_LT(at_kill, 10);  // 400 steps are 10 episodes of reach
  // Without --resume the runner would start the cell afresh; with it the run continues.
  RunnerOptions o = QuietBenchOptions(killed, 1);
  o.resume = true;
  ASSERT_EQ(RunBench(plan, o).ok, 1);
  EXPECT_THAT(ReadFile(CellDir(killed, id) + "/log.txt"), HasSubstr("(resumed at step "));
  EXPECT_EQ(LogWithoutTimes(RlRunDir(killed, id) + "/train_log.jsonl"),
            LogWithoutTimes(RlRunDir(straight, id) + "/train_log.jsonl"));
  EXPECT_EQ(EpisodesWithoutTimes(RlEvalPath(RlRunDir(killed, id))),
            EpisodesWithoutTimes(RlEvalPath(RlRunDir(straight, id))));
  EXPECT_EQ(ReadFile(killed + "/episodes.jsonl"), ReadFile(straight + "/episodes.jsonl"));
}

// The shipped rl_quick suite, shrunk: its TD-MPC and DiffTOP-RL entries with tiny networks, 80 steps and 2 test episodes; run by the local runner, as cell jobs, and as
// Slurm array tasks (a fake sbatch; the tasks run by hand as Slurm would), all giving the same files.
TEST_F(RlSuiteDirs, RlQuickRunsLocallyAsCellJobsAndAsSlurmArrays) {
  SuiteConfig suite = LoadSuiteConfig("rl_quick");
  const std::vector<std::string> kinds = RlAgentKinds();
  std::erase_if(suite.policies, [&](const SuitePolicyConfig& p) {
    return std::find(kinds.begin(), kinds.end(), p.name) == kinds.end();
  });
  for (SuitePolicyConfig& p : suite.policies) p.steps = 80;
  suite.rl->report_steps = {40, 80};
  suite.eval_episodes = 2;
  const SuiteConfig tiny = LoadSuiteConfigFromString(TinySuite("[0]", 80), SuiteFile());
  suite.set = tiny.set;
  const SuitePlan plan = PlanSuite(suite);
  ASSERT_EQ(plan.cells.size(), 2 * suite.policies.size());
  const std::string local = Root("local");
  ASSERT_EQ(RunBench(plan, QuietBenchOptions(local, 2)).ok, static_cast<int>(plan.cells.size()));
  EXPECT_THAT(ReadFile(local + "/table.md"), HasSubstr("# Results of RL suite `rl_quick`"));

  // Cell jobs (`difftop bench --cell`), one after the other.
  CellJobOptions jobs;
  jobs.out_dir = Root("jobs");
  jobs.executable = DIFFTOP_EXECUTABLE;
  jobs.progress = false;
  for (const std::string& id : ListCells(plan)) EXPECT_TRUE(RunCellJob(plan, id, jobs).ok()) << id;
  for (const char* f : {"episodes.jsonl", "cells.jsonl"}) {
    EXPECT_EQ(ReadFile(jobs.out_dir + "/" + f), ReadFile(local + "/" + f)) << f;
  }
  EXPECT_THAT(FormatStatus(plan, jobs.out_dir, CellStates(plan, jobs.out_dir)),
              HasSubstr(std::to_string(plan.cells.size()) + " cells: " + std::to_string(plan.cells.size()) +
                        " done"));

  // Slurm: one array of the cells (no demonstrations, no levels above 0), re-planned from suite.yaml.
  const std::string fake = Root("fake"), out = Root("slurm");
  fs::create_directories(fake);
  std::ofstream(fake + "/sbatch") << "#!/bin/sh\necho \"$*\" >> " + fake + "/args\necho 101\n";
  std::ofstream(fake + "/squeue") << "#!/bin/sh\nexit 0\n";
  fs::permissions(fake + "/sbatch", fs::perms::owner_all);
  fs::permissions(fake + "/squeue", fs::perms::owner_all);
  SlurmOptions o;
  o.sbatch = fake + "/sbatch";
  o.squeue = fake + "/squeue";
  o.executable = DIFFTOP_EXECUTABLE;
  o.progress = false;
  const SlurmSubmission s = SubmitToSlurm(plan, out, o);
  EXPECT_EQ(s.to_run, static_cast<int>(plan.cells.size()));
  EXPECT_EQ(s.demos, 0);
  ASSERT_EQ(s.job_ids.size(), 1u);
  for (std::size_t k = 0; k < plan.cells.size(); ++k) {
    std::string output;
    const int rc = Shell("SLURM_ARRAY_TASK_ID=" + std::to_string(k) + " bash " + out + "/slurm/s1-level0.sh", &output);
    EXPECT_EQ(rc, 0) << output;
  }
  for (const char* f : {"episodes.jsonl", "cells.jsonl"}) {
    EXPECT_EQ(ReadFile(out + "/" + f), ReadFile(local + "/" + f)) << f;
  }
}

// ---- The report against values computed by hand.

Json EvalLine(int64_t step, double ret, bool once, bool at_end, double act_ms, double update_ms) {
  Json l = {{"env_step", step}, {"wall_s", step / 10.0}, {"return", 0.0}};
  if (ret == ret) {
    l["eval_return"] = ret;
    l["eval_success_once"] = once ? 1.0 : 0.0;
    l["eval_success"] = at_end ? 1.0 : 0.0;
  }
  if (act_ms == act_ms) l["act_ms"] = act_ms;
  if (update_ms == update_ms) l["update_ms"] = update_ms;
  return l;
}

BenchEpisode TestEpisode(uint64_t train_seed, uint64_t seed, double ret, bool once) {
  BenchEpisode e;
  e.policy = e.policy_kind = "tdmpc";
  e.train_seed = train_seed;
  e.record.task = "reach";
  e.record.obs = "state";
  e.record.policy = "tdmpc";
  e.record.seed = seed;
  e.record.success_once = once;
  e.record.metrics["return"] = ret;
  e.record.steps = 40;
  return e;
}

TEST_F(RlSuiteDirs, ReportTablesMatchValuesComputedByHand) {
  const std::string dir = Root("report");
  const double nan = std::nan("");
  // Seed 0 evaluates at 100 and 200, seed 1 at 120 and 240 (the first at or after each report step
  // counts), seed 2 only at 100 (its log ends at 150); seed 3 failed.
  const std::vector<std::vector<Json>> logs = {
      {EvalLine(50, nan, false, false, 2.0, 10.0), EvalLine(100, 10.0, false, false, nan, nan),
       EvalLine(200, 20.0, true, true, 4.0, 20.0)},
      {EvalLine(120, 12.0, true, false, 5.0, 30.0), EvalLine(240, 30.0, true, true, nan, nan)},
      {EvalLine(100, 14.0, false, false, nan, nan), EvalLine(150, nan, false, false, nan, nan)}};
  std::string cells;
  for (uint64_t s = 0; s < 4; ++s) {
    const std::string id = "reach/state/tdmpc/seed" + std::to_string(s);
    cells += DumpJson(CellStatusToJson({id, "reach", "state", "tdmpc", "tdmpc", s,
                                        s < 3 ? CellState::kOk : CellState::kFailed,
                                        s < 3 ? "" : "training: boom"})) +
             "\n";
    if (s == 3) continue;
    fs::create_directories(dir + "/cells/" + id + "/checkpoint");
    std::string text;
    for (const Json& l : logs[s]) text += DumpJson(l) + "\n";
    std::ofstream(dir + "/cells/" + id + "/checkpoint/train_log.jsonl") << text;
  }
  std::ofstream(dir + "/cells.jsonl") << cells;
  // Test returns per seed: (1 + 3) / 2 = 2, (4 + 6) / 2 = 5, (7 + 9) / 2 = 8; success_once 0.5, 1, 0.
  std::string episodes;
  for (const BenchEpisode& e :
       {TestEpisode(0, 7, 1.0, true), TestEpisode(0, 8, 3.0, false), TestEpisode(1, 7, 4.0, true),
        TestEpisode(1, 8, 6.0, true), TestEpisode(2, 7, 7.0, false), TestEpisode(2, 8, 9.0, false)}) {
    episodes += DumpJson(BenchEpisodeToJson(e)) + "\n";
  }
  std::ofstream(dir + "/episodes.jsonl") << episodes;
  std::ofstream(dir + "/suite.yaml") << "name: hand\nrl: {report_steps: [100, 200]}\ntasks: [{task: reach}]\n"
                                        "policies: [{name: tdmpc, steps: 200}]\n";
  WriteReport(dir);  // dispatches to the RL report

  const double t2 = 4.302652729749464, t1 = 12.706204736174698;  // t_{0.975} with 2 and 1 degrees of freedom
  std::vector<RlCellLog> read;
  for (uint64_t s = 0; s < 3; ++s) {
    RlCellLog l = ReadRlCellLog(dir + "/cells/reach/state/tdmpc/seed" + std::to_string(s) +
                                "/checkpoint/train_log.jsonl");
    l.task = "reach";
    l.obs = "state";
    l.agent = "tdmpc";
    l.seed = s;
    read.push_back(std::move(l));
  }
  EXPECT_DOUBLE_EQ(read[0].act_ms, 3.0);
  EXPECT_DOUBLE_EQ(read[0].update_ms, 15.0);
  EXPECT_TRUE(std::isnan(read[2].act_ms));
  const RlTable t =
      BuildRlTable(ReadCellStatuses(dir + "/cells.jsonl"), read, ReadBenchEpisodes(dir + "/episodes.jsonl"),
                   {100, 200}, SuccessMetric::kSuccessOnce);
  ASSERT_EQ(t.rows.size(), 1u);
  const RlRow& r = t.rows[0];
  EXPECT_EQ(r.cells, 4);
  EXPECT_EQ(r.failed, 1);
  ASSERT_EQ(t.failures.size(), 1u);
  // Return at 100: {10, 12, 14}: mean 12, sd 2.
  EXPECT_EQ(r.return_at[0].n, 3);
  EXPECT_DOUBLE_EQ(r.return_at[0].mean, 12.0);
  EXPECT_NEAR(r.return_at[0].ci.hi - 12.0, t2 * 2.0 / std::sqrt(3.0), 1e-9);
  // Return at 200: {20, 30} (seed 2 never got there): mean 25, sd sqrt(50).
  EXPECT_EQ(r.return_at[1].n, 2);
  EXPECT_DOUBLE_EQ(r.return_at[1].mean, 25.0);
  EXPECT_NEAR(r.return_at[1].ci.lo, 25.0 - t1 * std::sqrt(50.0) / std::sqrt(2.0), 1e-9);
  // Success (success_once) at 100: {0, 1, 0}.
  EXPECT_NEAR(r.success_at[0].mean, 1.0 / 3.0, 1e-12);
  // Final test return {2, 5, 8}: mean 5, sd 3; success {0.5, 1, 0}.
  EXPECT_EQ(r.test_return.n, 3);
  EXPECT_DOUBLE_EQ(r.test_return.mean, 5.0);
  EXPECT_NEAR(r.test_return.ci.hi, 5.0 + t2 * 3.0 / std::sqrt(3.0), 1e-9);
  EXPECT_DOUBLE_EQ(r.test_success.mean, 0.5);
  // Compute over the cells that have it: act_ms {3, 5}, update_ms {15, 30}.
  EXPECT_EQ(r.act_ms.n, 2);
  EXPECT_DOUBLE_EQ(r.act_ms.mean, 4.0);
  EXPECT_DOUBLE_EQ(r.update_ms.mean, 22.5);

  // The files say the same.
  const std::string md = ReadFile(dir + "/table.md");
  EXPECT_THAT(
      md, HasSubstr("| reach | state | tdmpc | 12.0 [" + FormatFixed(12.0 - t2 * 2.0 / std::sqrt(3.0), 1) +
                    ", " + FormatFixed(12.0 + t2 * 2.0 / std::sqrt(3.0), 1) + "] (3 seeds) | 25.0 ["));
  EXPECT_THAT(md, HasSubstr("5.0 [" + FormatFixed(5.0 - t2 * std::sqrt(3.0), 1) + ", " +
                            FormatFixed(5.0 + t2 * std::sqrt(3.0), 1) + "] (3 seeds), 1/4 failed |"));
  // Final test success {0.5, 1, 0}: 0.5 +- 1.24, shown clipped to [0, 1]; the CSV keeps the ends.
  EXPECT_THAT(md, HasSubstr("| 0.50 [0.00, 1.00] (3 seeds), 1/4 failed |"));
  EXPECT_LT(r.test_success.ci.lo, 0.0);
  EXPECT_GT(r.test_success.ci.hi, 1.0);
  EXPECT_THAT(md, HasSubstr("- reach/state/tdmpc/seed3: training: boom"));
  const std::string csv = ReadFile(dir + "/table.csv");
  EXPECT_THAT(csv, HasSubstr("task,obs,agent,cells,failed,pending,val_return@100 mean,val_return@100 t_lo"));
  EXPECT_THAT(csv, HasSubstr("reach,state,tdmpc,4,1,0,12,"));
  EXPECT_THAT(csv, HasSubstr("," + FormatShortest(0.5 - t2 * 0.5 / std::sqrt(3.0)) + ","));
  // Curves: evaluation k of every seed; the second point has seeds 0, 1 and 2 (its log has no second eval).
  const std::vector<RlCurve> curves = BuildRlCurves(read, SuccessMetric::kSuccessOnce);
  ASSERT_EQ(curves.size(), 1u);
  ASSERT_EQ(curves[0].points.size(), 2u);
  EXPECT_EQ(curves[0].points[0].ret.n, 3);
  EXPECT_DOUBLE_EQ(curves[0].points[0].env_step, (100.0 + 120.0 + 100.0) / 3.0);
  EXPECT_EQ(curves[0].points[1].ret.n, 2);
  EXPECT_DOUBLE_EQ(curves[0].points[1].ret.mean, 25.0);
  EXPECT_TRUE(fs::exists(dir + "/curves/rl_reach_state.png"));
  EXPECT_THAT(ReadFile(dir + "/curves/rl_curves.csv"), HasSubstr("reach,state,tdmpc,1,2,220,"));
}


TEST_F(RlSuiteDirs, PairedDifferencesAreEachAgentMinusTheFirstPerSeed) {
  const std::string dir = Root("paired");
  const double nan = std::nan("");
  // Return at 100 (validation): tdmpc {10, 12, 14}, difftop_rl {13, 12, 20}: differences {3, 0, 6}.
  // Final test returns: tdmpc {2, 5, 8}, difftop_rl {4, 4} (its seed 2 is pending): {2, -1} over seeds 0, 1.
  const std::map<std::string, std::vector<double>> at100 = {{"tdmpc", {10, 12, 14}}, {"difftop_rl", {13, 12, 20}}};
  const std::map<std::string, std::vector<double>> test = {{"tdmpc", {2, 5, 8}}, {"difftop_rl", {4, 4}}};
  std::string cells, episodes;
  for (const std::string agent : {"tdmpc", "difftop_rl"}) {
    for (uint64_t s = 0; s < 3; ++s) {
      const std::string id = "reach/state/" + agent + "/seed" + std::to_string(s);
      const bool done = s < test.at(agent).size();
      cells += DumpJson(CellStatusToJson({id, "reach", "state", agent, agent, s,
                                          done ? CellState::kOk : CellState::kPending, ""})) +
               "\n";
      fs::create_directories(dir + "/cells/" + id + "/checkpoint");
      std::ofstream(dir + "/cells/" + id + "/checkpoint/train_log.jsonl")
          << DumpJson(EvalLine(100, at100.at(agent)[s], s == 0, s == 0, nan, nan)) + "\n";
      if (!done) continue;
      BenchEpisode e = TestEpisode(s, 7, test.at(agent)[s], true);
      e.policy = e.policy_kind = e.record.policy = agent;
      episodes += DumpJson(BenchEpisodeToJson(e)) + "\n";
    }
  }
  std::ofstream(dir + "/cells.jsonl") << cells;
  std::ofstream(dir + "/episodes.jsonl") << episodes;
  std::ofstream(dir + "/suite.yaml") << "name: hand\nrl: {report_steps: [100]}\ntasks: [{task: reach}]\n"
                                        "policies: [{name: tdmpc, steps: 100}, {name: difftop_rl, steps: 100}]\n";
  WriteReport(dir);

  std::vector<RlCellLog> read;
  for (const std::string agent : {"tdmpc", "difftop_rl"}) {
    for (uint64_t s = 0; s < 3; ++s) {
      RlCellLog l = ReadRlCellLog(dir + "/cells/reach/state/" + agent + "/seed" + std::to_string(s) +
                                  "/checkpoint/train_log.jsonl");
      l.task = "reach";
      l.obs = "state";
      l.agent = agent;
      l.seed = s;
      read.push_back(std::move(l));
    }
  }
  const RlTable t = BuildRlTable(ReadCellStatuses(dir + "/cells.jsonl"), read,
                                 ReadBenchEpisodes(dir + "/episodes.jsonl"), {100}, SuccessMetric::kSuccessOnce);
  ASSERT_EQ(t.paired.size(), 1u);  // the first agent has no row of its own
  const RlPaired& d = t.paired[0];
  EXPECT_EQ(d.a, "difftop_rl");
  EXPECT_EQ(d.b, "tdmpc");
  const double t2 = 4.302652729749464, t1 = 12.706204736174698;
  ASSERT_EQ(d.return_at.size(), 1u);
  EXPECT_EQ(d.return_at[0].n, 3);
  EXPECT_DOUBLE_EQ(d.return_at[0].mean, 3.0);
  EXPECT_NEAR(d.return_at[0].ci.hi, 3.0 + t2 * 3.0 / std::sqrt(3.0), 1e-9);
  // Success at 100: seed 0 succeeded for both, the others for neither: differences {0, 0, 0}.
  EXPECT_DOUBLE_EQ(d.success_at[0].mean, 0.0);
  EXPECT_EQ(d.test_return.n, 2);
  EXPECT_DOUBLE_EQ(d.test_return.mean, 0.5);
  EXPECT_NEAR(d.test_return.ci.lo, 0.5 - t1 * std::sqrt(4.5) / std::sqrt(2.0), 1e-9);
  EXPECT_DOUBLE_EQ(d.test_success.mean, 0.0);

  const std::string md = ReadFile(dir + "/table.md");
  EXPECT_THAT(md, HasSubstr("## Paired differences"));
  EXPECT_THAT(md, HasSubstr("| reach | state | difftop_rl - tdmpc | +3.0 [" +
                            FormatFixed(3.0 - t2 * std::sqrt(3.0), 1) + ", +" +
                            FormatFixed(3.0 + t2 * std::sqrt(3.0), 1) + "] (3 seeds) | +0.5 ["));
}

}  // namespace
}  // namespace difftop
