// Suites: the typed schema, every load-time check with its located message, the expansion into cells
// (order, ids, bases, fingerprints, demonstration files), and the shipped suites (validated against the
// policies registered today; entries of policies still being written are set aside by name).
#include "apps/suite.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "apps/policies.h"
#include "core/errors.h"
#include "core/paths.h"
#include "tasks/registry.h"
#include "tests/apps/apps_testing.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

// A suite file "in" tests/data/suites/, so relative paths resolve there (bc_tiny.yaml).
std::string SuiteFile() { return RepoRoot() + "/tests/data/suites/inline.yaml"; }

SuitePlan Plan(const std::string& yaml) { return testing::PlanSuiteText(yaml, SuiteFile()); }
std::string PlanError(const std::string& yaml) { return testing::PlanSuiteError(yaml, SuiteFile()); }

const char kTwoEntries[] = R"(name: t
tasks:
  - {task: lift_cube}
seeds: [0, 1]
demos: 4
eval_episodes: 3
policies:
  - {name: bc, config: bc_tiny.yaml}
  - {name: bc_short, policy: bc, config: bc_tiny.yaml, steps: 20}
)";

TEST(SuiteTest, ExpandsIntoCellsInSuiteOrder) {
  const SuitePlan plan = Plan(kTwoEntries);
  ASSERT_EQ(plan.tasks.size(), 1u);
  EXPECT_EQ(plan.tasks[0].name, "lift_cube");
  ASSERT_EQ(plan.demos.size(), 1u);
  EXPECT_EQ(plan.demos[0].id, "lift_cube/state");
  EXPECT_EQ(plan.demos[0].episodes, 4);
  EXPECT_THAT(plan.demos[0].file, StartsWith("demos/lift_cube-state-n4-"));
  ASSERT_EQ(plan.cells.size(), 4u);
  const std::vector<std::string> ids = {"lift_cube/state/bc/seed0", "lift_cube/state/bc/seed1",
                                        "lift_cube/state/bc_short/seed0", "lift_cube/state/bc_short/seed1"};
  for (std::size_t i = 0; i < ids.size(); ++i) EXPECT_EQ(plan.cells[i].id, ids[i]);
  const CellSpec& c = plan.cells[3];
  EXPECT_EQ(c.policy, "bc_short");
  EXPECT_EQ(c.policy_kind, "bc");
  EXPECT_EQ(c.train_seed, 1u);
  ASSERT_TRUE(c.steps.has_value());
  EXPECT_EQ(*c.steps, 20);
  EXPECT_EQ(c.policy_config, RepoRoot() + "/tests/data/suites/bc_tiny.yaml");
  EXPECT_EQ(c.demos_file, plan.demos[0].file);
  EXPECT_EQ(c.eval_seed_start, plan.tasks[0].eval.seed_start);  // the task's eval split by default
  EXPECT_EQ(c.eval_episodes, 3);
  EXPECT_EQ(c.videos, 2);
  // The resolved suite fills the defaults in.
  EXPECT_EQ(plan.suite.tasks[0].observations, std::vector<std::string>{"state"});
  EXPECT_EQ(*plan.suite.tasks[0].demos, 4);
  EXPECT_EQ(plan.suite.policies[0].policy, "bc");
}

TEST(SuiteTest, FingerprintsFollowTheInputsAndNothingElse) {
  const SuitePlan a = Plan(kTwoEntries);
  const SuitePlan b = Plan(kTwoEntries);
  std::set<std::string> distinct;
  for (std::size_t i = 0; i < a.cells.size(); ++i) {
    EXPECT_EQ(a.cells[i].fingerprint, b.cells[i].fingerprint);  // stable
    EXPECT_EQ(a.cells[i].fingerprint.size(), 16u);
    distinct.insert(a.cells[i].fingerprint);
  }
  EXPECT_EQ(distinct.size(), 4u);  // seeds and steps differ
  // More evaluation episodes change every cell; more demonstrations change the demos file too.
  std::string yaml = kTwoEntries;
  const SuitePlan more_eval = Plan(yaml.replace(yaml.find("eval_episodes: 3"), 16, "eval_episodes: 5"));
  EXPECT_NE(more_eval.cells[0].fingerprint, a.cells[0].fingerprint);
  EXPECT_EQ(more_eval.demos[0].file, a.demos[0].file);
  yaml = kTwoEntries;
  const SuitePlan more_demos = Plan(yaml.replace(yaml.find("demos: 4"), 8, "demos: 6"));
  EXPECT_NE(more_demos.demos[0].file, a.demos[0].file);
  EXPECT_NE(more_demos.cells[0].fingerprint, a.cells[0].fingerprint);
  // Videos do not change results, so they do not change fingerprints.
  const SuitePlan videos = Plan(std::string(kTwoEntries) + "videos: 0\n");
  EXPECT_EQ(videos.cells[0].fingerprint, a.cells[0].fingerprint);
  EXPECT_EQ(Fingerprint(""), "cbf29ce484222325");  // FNV-1a 64 offset basis
  EXPECT_EQ(Fingerprint("a"), "af63dc4c8601ec8c");
}

TEST(SuiteTest, BasesLinkCellsOfTheSameTaskModeAndSeed) {
  const SuitePlan plan = Plan(R"(name: t
tasks: [{task: lift_cube, observations: [state, pointcloud]}]
seeds: [3]
demos: 4
policies:
  - {name: on_bc, policy: bc, base: bc, config: bc_tiny.yaml}
  - {name: bc, config: bc_tiny.yaml}
)");
  ASSERT_EQ(plan.cells.size(), 4u);
  EXPECT_EQ(plan.cells[0].id, "lift_cube/state/on_bc/seed3");  // suite order, whatever the dependencies
  EXPECT_EQ(plan.cells[0].base, "bc");
  EXPECT_EQ(plan.cells[0].base_cell, "lift_cube/state/bc/seed3");
  EXPECT_EQ(plan.cells[2].id, "lift_cube/pointcloud/on_bc/seed3");
  EXPECT_EQ(plan.cells[2].base_cell, "lift_cube/pointcloud/bc/seed3");
  EXPECT_TRUE(plan.cells[1].base_cell.empty());
  EXPECT_EQ(plan.demos.size(), 2u);
  EXPECT_EQ(plan.cells[2].demos, "lift_cube/pointcloud");
}

TEST(SuiteTest, PolicyObservationFiltersSelectModes) {
  const SuitePlan plan = Plan(R"(name: t
tasks: [{task: lift_cube}]
observations: [state, rgb]
demos: 4
policies:
  - {name: bc, config: bc_tiny.yaml}
  - {name: bc_state_only, policy: bc, config: bc_tiny.yaml, observations: [state]}
)");
  std::vector<std::string> ids;
  for (const CellSpec& c : plan.cells) ids.push_back(c.id);
  EXPECT_EQ(ids, (std::vector<std::string>{"lift_cube/state/bc/seed0", "lift_cube/state/bc_state_only/seed0",
                                           "lift_cube/rgb/bc/seed0"}));
}

// An entry's `tasks` filter: its cells exist on those tasks only, and its fingerprints there are those it
// has without the filter (adding a filtered entry to a suite keeps every finished cell of --resume).
TEST(SuiteTest, PolicyTaskFiltersSelectTasks) {
  const std::string head = "name: t\ntasks: [{task: lift_cube}, {task: push_t}]\ndemos: 4\npolicies:\n"
                           "  - {name: bc, config: bc_tiny.yaml}\n";
  const SuitePlan plan = Plan(head + "  - {name: bc_lift, policy: bc, config: bc_tiny.yaml, tasks: [lift_cube]}\n"
                                     "  - {name: r, policy: residual, base: bc_lift, tasks: [lift_cube]}\n");
  std::vector<std::string> ids;
  for (const CellSpec& c : plan.cells) ids.push_back(c.id);
  EXPECT_EQ(ids, (std::vector<std::string>{"lift_cube/state/bc/seed0", "lift_cube/state/bc_lift/seed0",
                                           "lift_cube/state/r/seed0", "push_t/state/bc/seed0"}));
  const SuitePlan unfiltered = Plan(head);
  ASSERT_EQ(unfiltered.cells.size(), 2u);
  EXPECT_EQ(plan.cells[0].fingerprint, unfiltered.cells[0].fingerprint);
  EXPECT_EQ(plan.cells[3].fingerprint, unfiltered.cells[1].fingerprint);
  // A name that is not one of the suite's tasks, a repeat, and a base that does not run where its
  // dependent does are refused, located at the entry.
  EXPECT_THAT(PlanError(head + "  - {name: x, policy: bc, tasks: [lift]}\n"),
              HasSubstr("policies[1] (x).tasks: 'lift' is not a task of this suite (its tasks: lift_cube, push_t)"));
  EXPECT_THAT(PlanError(head + "  - {name: x, policy: bc, tasks: [push_t, push_t]}\n"),
              HasSubstr("policies[1] (x).tasks lists 'push_t' twice"));
  EXPECT_THAT(PlanError(head + "  - {name: b, policy: bc, tasks: [push_t]}\n  - {name: r, policy: residual, base: b}\n"),
              HasSubstr("policies[2] (r) runs on lift_cube with observation mode state but its base 'b' does not "
                        "(its tasks: push_t; its observations: all)"));
}

TEST(SuiteTest, PerTaskStepsOverrideTheEntrysSteps) {
  const SuitePlan plan = Plan(R"(name: t
tasks:
  - {task: lift_cube, steps: {bc: 7}}
  - {task: push_t}
demos: 4
policies:
  - {name: bc, config: bc_tiny.yaml, steps: 30}
  - {name: other, policy: bc, config: bc_tiny.yaml}
)");
  ASSERT_EQ(plan.cells.size(), 4u);
  EXPECT_EQ(plan.cells[0].steps, std::optional<int64_t>(7));   // lift_cube/state/bc
  EXPECT_EQ(plan.cells[1].steps, std::nullopt);                // lift_cube/state/other: the config's
  EXPECT_EQ(plan.cells[2].steps, std::optional<int64_t>(30));  // push_t/state/bc
  EXPECT_THAT(PlanError("name: t\ntasks: [{task: lift_cube, steps: {bcc: 7}}]\npolicies: [{name: bc}]\n"),
              HasSubstr("tasks[0].steps: 'bcc' names no policy entry of the suite (entries: bc)"));
}

// Each bad suite fails at load time, located in the suite file, naming what is wrong.
TEST(SuiteTest, UnknownKeysAreLocated) {
  const std::string e = PlanError("name: t\ntasks: [{task: lift_cube}]\npolicies: [{name: bc}]\nseed: [0]\n");
  EXPECT_THAT(e, StartsWith(SuiteFile() + ":4:1: "));
  EXPECT_THAT(e, HasSubstr("unknown key 'seed'"));
  EXPECT_THAT(e, HasSubstr("seeds"));  // the valid keys are listed
  const std::string nested =
      PlanError("name: t\ntasks: [{task: lift_cube}]\npolicies:\n  - name: bc\n    step: 10\n");
  EXPECT_THAT(nested, StartsWith(SuiteFile() + ":5:5: "));
  EXPECT_THAT(nested, HasSubstr("unknown key 'step'"));
}

TEST(SuiteTest, UnknownTasksAndPoliciesAreLocated) {
  const std::string task = PlanError("name: t\ntasks:\n  - {task: lift_cub}\npolicies: [{name: bc}]\n");
  EXPECT_THAT(task, StartsWith(SuiteFile() + ":3:5: "));
  EXPECT_THAT(task, HasSubstr("tasks[0].task: unknown task 'lift_cub'"));
  EXPECT_THAT(task, HasSubstr("push_t"));  // lists the registered ones
  const std::string path = PlanError("name: t\ntasks: [{task: no/such.yaml}]\npolicies: [{name: bc}]\n");
  EXPECT_THAT(path, HasSubstr("tasks[0].task: file 'no/such.yaml' not found"));
  const std::string policy =
      PlanError("name: t\ntasks: [{task: lift_cube}]\npolicies:\n  - {name: bc}\n  - {name: difusion}\n");
  EXPECT_THAT(policy, StartsWith(SuiteFile() + ":5:5: "));
  EXPECT_THAT(policy, HasSubstr("policies[1] (difusion): unknown policy 'difusion' (registered: bc"));
  const std::string kind =
      PlanError("name: t\ntasks: [{task: lift_cube}]\npolicies: [{name: x, policy: nope}]\n");
  EXPECT_THAT(kind, HasSubstr("unknown policy 'nope'"));
}

TEST(SuiteTest, BadBasesAndCyclesAreLocated) {
  const std::string missing = PlanError(
      "name: t\ntasks: [{task: lift_cube}]\npolicies:\n  - {name: bc}\n  - {name: r, policy: bc, base: "
      "bcc}\n");
  EXPECT_THAT(missing, StartsWith(SuiteFile() + ":5:5: "));
  EXPECT_THAT(missing, HasSubstr("base 'bcc' names no policy entry of the suite (entries: bc, r)"));
  const std::string cycle = PlanError(
      "name: t\ntasks: [{task: lift_cube}]\npolicies:\n  - {name: a, policy: bc, base: b}\n"
      "  - {name: b, policy: bc, base: a}\n");
  EXPECT_THAT(cycle, StartsWith(SuiteFile() + ":4:5: "));
  EXPECT_THAT(cycle, HasSubstr("the bases form a cycle: a -> b -> a"));
  const std::string self =
      PlanError("name: t\ntasks: [{task: lift_cube}]\npolicies: [{name: a, policy: bc, base: a}]\n");
  EXPECT_THAT(self, HasSubstr("cycle: a -> a"));
  const std::string modes = PlanError(
      "name: t\ntasks: [{task: lift_cube}]\nobservations: [state, rgb]\npolicies:\n"
      "  - {name: bc, observations: [state]}\n  - {name: r, policy: bc, base: bc}\n");
  EXPECT_THAT(modes, HasSubstr("(r) runs on lift_cube with observation mode rgb but its base 'bc' does not"));
}

TEST(SuiteTest, OtherMistakesAreLocated) {
  EXPECT_THAT(PlanError("name: t\ntasks: [{task: lift_cube}]\npolicies: [{name: bc}, {name: bc}]\n"),
              HasSubstr("policies[1].name: policy entry 'bc' is listed twice"));
  EXPECT_THAT(PlanError("name: t\ntasks: [{task: lift_cube}, {task: lift_cube}]\npolicies: [{name: bc}]\n"),
              HasSubstr("tasks[1]: task 'lift_cube' is listed twice"));
  EXPECT_THAT(PlanError("name: t\ntasks: [{task: lift_cube}]\npolicies: [{name: 'b c', policy: bc}]\n"),
              HasSubstr("policies[0].name 'b c' must use only"));
  EXPECT_THAT(PlanError("name: t\ntasks: [{task: lift_cube}]\npolicies: [{name: bc}]\nseeds: [1, 1]\n"),
              HasSubstr("seeds lists training seed 1 twice"));
  EXPECT_THAT(
      PlanError("name: t\ntasks: [{task: lift_cube}]\npolicies: [{name: bc, config: missing.yaml}]\n"),
      HasSubstr("policies[0].config: file 'missing.yaml' not found"));
  EXPECT_THAT(
      PlanError("name: t\ntasks: [{task: lift_cube}]\nobservations: [depth]\npolicies: [{name: bc}]\n"),
      HasSubstr("expected observations to be one of: state, rgb, pointcloud"));
  EXPECT_THAT(PlanError("name: t\ntasks: [{task: lift_cube, demos: 10, eval_seed_start: 5}]\n"
                        "policies: [{name: bc}]\n"),
              HasSubstr("the evaluation seeds (eval_split: test) [5, 55) overlap the demonstration seeds (10 demos) "
                        "[0, 10)"));
  EXPECT_THAT(PlanError("name: t\ntasks: [{task: lift_cube}]\npolicies: [{name: bc}]\ncheckpoint: best\n"),
              HasSubstr("expected checkpoint to be one of: last"));
  EXPECT_THAT(PlanError("name: t\ntasks: [{task: lift_cube}]\n"), HasSubstr("missing key 'policies'"));
  EXPECT_THAT(PlanError("name: t\ntasks: [{task: lift_cube}]\npolicies: [{name: bc}]\ndemos: 0\n"),
              HasSubstr("demos"));
}

// The protocol's splits: test by default, validation on request; evaluation seeds that reach the other
// split or the demonstrations are refused, and so are demonstrations that reach validation or test seeds.
TEST(SuiteTest, EvalSplitChoosesTheSeedsAndTheOtherSplitIsRefused) {
  const SuitePlan test = Plan(kTwoEntries);
  EXPECT_EQ(test.cells[0].eval_split, EvalSplit::kTest);
  EXPECT_EQ(test.cells[0].eval_seed_start, test.tasks[0].eval.seed_start);
  EXPECT_EQ(test.cells[0].validation_seed_start, test.tasks[0].validation.seed_start);
  EXPECT_EQ(test.cells[0].validation_episodes, test.tasks[0].validation.episodes);
  const std::string base = "name: t\ntasks: [{task: lift_cube}]\npolicies: [{name: bc}]\n";
  const SuitePlan validation = Plan(base + "eval_split: validation\n");
  EXPECT_EQ(validation.cells[0].eval_split, EvalSplit::kValidation);
  EXPECT_EQ(validation.cells[0].eval_seed_start, validation.tasks[0].validation.seed_start);
  EXPECT_EQ(validation.cells[0].eval_episodes, validation.tasks[0].validation.episodes);
  EXPECT_NE(validation.cells[0].fingerprint, Plan(base).cells[0].fingerprint);
  EXPECT_THAT(PlanError(base + "eval_split: validation\neval_seed_start: 100010\n"),
              HasSubstr("tasks[0] (lift_cube): the evaluation seeds (eval_split: validation) [100010, 100060) "
                        "overlap the task's test seeds (its `eval` split) [100000, 100050)"));
  EXPECT_THAT(PlanError(base + "eval_seed_start: 50020\n"),
              HasSubstr("the evaluation seeds (eval_split: test) [50020, 50070) overlap the task's validation "
                        "seeds [50000, 50050)"));
  EXPECT_THAT(PlanError(base + "demos: 50010\n"),
              HasSubstr("the demonstration seeds (50010 demos) [0, 50010) overlap the task's validation seeds"));
  EXPECT_THAT(PlanError(base + "eval_split: tuning\n"), HasSubstr("expected eval_split to be one of: test, validation"));
}

// noop and expert need no demonstrations and no training: one cell per (task, mode), whatever the seeds.
TEST(SuiteTest, ReferenceRowsAreOneUntrainedCellPerTaskAndMode) {
  const SuitePlan plan = Plan(std::string(kTwoEntries) + "  - {name: noop}\n  - {name: scripted, policy: expert}\n");
  ASSERT_EQ(plan.cells.size(), 6u);  // 2 entries x 2 seeds + 2 reference cells
  const CellSpec& noop = plan.cells[4];
  EXPECT_EQ(noop.id, "lift_cube/state/noop/seed0");
  EXPECT_EQ(noop.policy_kind, "noop");
  EXPECT_EQ(noop.demos, "");  // needs none
  EXPECT_EQ(noop.demos_file, "");
  EXPECT_EQ(noop.policy_config, "");
  EXPECT_EQ(plan.cells[5].id, "lift_cube/state/scripted/seed0");
  EXPECT_EQ(plan.cells[5].policy_kind, "expert");
  EXPECT_EQ(noop.eval_seed_start, plan.cells[0].eval_seed_start);  // the same test seeds as everyone
  const std::string base = "name: t\ntasks: [{task: lift_cube}]\n";
  EXPECT_THAT(PlanError(base + "policies: [{name: noop, steps: 10}]\n"),
              HasSubstr("policies[0] (noop): the reference policy 'noop' is not trained and takes no `steps`"));
  EXPECT_THAT(PlanError(base + "policies: [{name: expert, config: bc_tiny.yaml}]\n"),
              HasSubstr("takes no `config`"));
  EXPECT_THAT(PlanError(base + "policies: [{name: noop}, {name: r, policy: residual, base: noop}]\n"),
              HasSubstr("policies[1] (r): base 'noop' is a reference row (noop), which has no checkpoint"));
  EXPECT_THAT(PlanError("name: t\ntasks: [{task: lift_cube, steps: {noop: 5}}]\npolicies: [{name: noop}]\n"),
              HasSubstr("tasks[0].steps: 'noop' is a reference row, which is not trained"));
}

TEST(SuiteTest, ComparisonsNameTwoEntries) {
  const std::string base = "name: t\ntasks: [{task: lift_cube}]\npolicies: [{name: bc}, {name: noop}]\n";
  EXPECT_EQ(Plan(base + "comparisons: [{a: bc, b: noop}]\n").suite.comparisons.size(), 1u);
  EXPECT_THAT(PlanError(base + "comparisons: [{a: bc, b: diffusion}]\n"),
              HasSubstr("comparisons[0]: 'diffusion' names no policy entry of the suite (entries: bc, noop)"));
  EXPECT_THAT(PlanError(base + "comparisons: [{a: bc, b: bc}]\n"), HasSubstr("compares 'bc' with itself"));
  EXPECT_THAT(PlanError(base + "comparisons: [{a: bc}]\n"), HasSubstr("a comparison needs both entries"));
}

TEST(SuiteTest, ChoicesAreEnumsAndASuiteBuiltInCodeIsChecked) {
  EXPECT_EQ(Plan(kTwoEntries).suite.success, SuccessMetric::kSuccessOnce);
  EXPECT_EQ(Plan(kTwoEntries).suite.checkpoint, CheckpointRule::kLast);
  const SuitePlan at_end = Plan(std::string(kTwoEntries) + "success: success_at_end\n");
  EXPECT_EQ(at_end.suite.success, SuccessMetric::kSuccessAtEnd);
  EXPECT_THAT(ToYaml(at_end.suite), HasSubstr("success: success_at_end"));
  EXPECT_THAT(PlanError(std::string(kTwoEntries) + "success: success_always\n"),
              HasSubstr("expected success to be one of: success_once, success_at_end"));
  // A suite built in code is held to the schema's constraints before anything is planned.
  SuiteConfig suite = LoadSuiteConfigFromString(kTwoEntries, SuiteFile());
  suite.videos = -1;
  try {
    PlanSuite(suite);
    ADD_FAILURE() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("PlanSuite: invalid config: videos = -1.0 is out of range"));
  }
  suite.videos = 0;
  suite.tasks.clear();
  EXPECT_THROW(PlanSuite(suite), std::invalid_argument);
}

TEST(SuiteTest, ResolvesShippedNamesAndRejectsUnknownOnes) {
  EXPECT_EQ(ResolveSuitePath("quick"), RepoRoot() + "/tasks/suites/quick.yaml");
  const std::vector<std::string> names = ShippedSuiteNames();
  EXPECT_EQ(names, (std::vector<std::string>{"baselines", "budgets", "claims", "faithful", "full", "observations",
                                             "perception", "quick", "rl", "rl_ablations", "rl_quick",
                                             "standard", "tune_diffusion_lr"}));
  try {
    ResolveSuitePath("quik");
    ADD_FAILURE() << "expected a ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("unknown suite 'quik' (shipped: baselines, budgets, claims, faithful, full, "
                                    "observations, perception, quick, rl, rl_ablations, rl_quick, standard, "
                                    "tune_diffusion_lr"));
  }
}

// Rule 5 (docs/protocol.md): with same_control every chunked non-ablation entry executes the same chunk;
// a Residual's control is its base's; the entry's `set` changes it; an ablation is exempt.
TEST(SuiteTest, SameControlRefusesChunkedHeadlineEntriesThatDiffer) {
  const std::string head = "name: t\ntasks: [{task: lift_cube}]\ndemos: 4\neval_episodes: 3\nsame_control: true\n"
                           "policies:\n  - {name: bc, config: bc_tiny.yaml}\n";  // horizon 8, 4 executed
  EXPECT_NO_THROW(Plan(head + "  - {name: bc2, policy: bc, config: bc_tiny.yaml}\n"));
  // bc_rnn acts one step at a time: not chunked, not held to it.
  EXPECT_NO_THROW(Plan(head + "  - {name: bc_rnn}\n"));
  const std::string difftop = "  - {name: difftop+bc, policy: difftop, base: bc}\n";  // shipped: 8, 4 executed
  EXPECT_NO_THROW(Plan(head + difftop));
  EXPECT_THAT(PlanError(head + "  - {name: bc16, policy: bc}\n"),
              HasSubstr("inline.yaml:8:5: policies[1] (bc16) executes horizon 16, n_action_steps 8 but policies[0] "
                        "(bc) executes horizon 8, n_action_steps 4: with same_control: true"));
  EXPECT_NO_THROW(Plan(head + "  - {name: bc16, policy: bc, ablation: true}\n"));
  EXPECT_NO_THROW(Plan(head + "  - {name: bc16, policy: bc, set: [policy.horizon=8, policy.n_action_steps=4]}\n"));
  // The Residual inherits its base's 2 executed actions.
  const std::string replan2 = "  - {name: bc2, policy: bc, config: bc_tiny.yaml, set: [policy.n_action_steps=2], "
                              "ablation: true}\n";
  EXPECT_NO_THROW(Plan(head + replan2));
  EXPECT_THAT(PlanError(head + replan2 + "  - {name: res, policy: residual, base: bc2}\n"),
              HasSubstr("policies[2] (res) executes horizon 8, n_action_steps 2 but policies[0] (bc)"));
  // Off (the default): anything goes.
  EXPECT_NO_THROW(Plan("name: t\ntasks: [{task: lift_cube}]\ndemos: 4\npolicies:\n  - {name: bc}\n  - {name: b, "
                       "policy: bc, config: bc_tiny.yaml}\n"));
  // An entry's set takes policy overrides only, and they must fit its config.
  EXPECT_THAT(PlanError(head + "  - {name: b, policy: bc, set: [task.horizon_steps=10], ablation: true}\n"),
              HasSubstr("policies[1] (b).set: 'task.horizon_steps=10' is not a policy override"));
  EXPECT_THAT(PlanError(head + "  - {name: b, policy: bc, set: [policy.no_such_key=1], ablation: true}\n"),
              HasSubstr("policies[1] (b).set: "));
}

// Rule 2: validation_eval (suite-wide, or per entry) goes into every trained cell and its fingerprint;
// more episodes than the validation range holds are refused, located; reference rows take none.
TEST(SuiteTest, ValidationEvalReachesTheCellsAndStaysOnValidationSeeds) {
  const std::string head = "name: t\ntasks: [{task: lift_cube}]\ndemos: 4\neval_episodes: 3\n";
  const std::string entries = "policies:\n  - {name: bc, config: bc_tiny.yaml}\n  - {name: b, policy: bc, config: "
                              "bc_tiny.yaml, validation_eval: {every_steps: 5, episodes: 2}}\n  - {name: noop}\n";
  const SuitePlan off = Plan(head + entries);
  const SuitePlan on = Plan(head + "validation_eval: {every_steps: 10, episodes: 4}\n" + entries);
  ASSERT_EQ(on.cells.size(), 3u);
  EXPECT_EQ(on.cells[0].validation_eval.every_steps, 10);
  EXPECT_EQ(on.cells[0].validation_eval.episodes, 4);
  EXPECT_EQ(on.cells[1].validation_eval.every_steps, 5);  // the entry's own
  EXPECT_FALSE(on.cells[2].validation_eval.enabled());    // noop is not trained
  EXPECT_FALSE(off.cells[0].validation_eval.enabled());
  EXPECT_NE(on.cells[0].fingerprint, off.cells[0].fingerprint);
  EXPECT_EQ(on.cells[1].fingerprint, off.cells[1].fingerprint);  // the same (own) validation_eval
  EXPECT_EQ(on.cells[2].fingerprint, off.cells[2].fingerprint);
  // lift_cube's validation range holds 50 seeds.
  EXPECT_THAT(PlanError(head + "validation_eval: {every_steps: 10, episodes: 51}\n" + entries),
              HasSubstr("inline.yaml:5:18: tasks[0] (lift_cube), policies[0] (bc).validation_eval: "
                        "validation_eval.episodes (51) exceeds lift_cube's validation range"));
  EXPECT_THAT(PlanError(head + "policies:\n  - {name: noop, validation_eval: {every_steps: 1}}\n"),
              HasSubstr("the reference policy 'noop' is not trained and takes no `validation_eval`"));
}

// The registered tasks that the imitation suites (standard, full) must cover: all but the control tasks
// without a robot (robot kind none: cartpole_swingup, reacher_easy), which are reinforcement-learning
// benchmarks (DMC's rewards, 1000-step episodes; docs/rewards.md), and reach, a task for online RL
// (docs/rl.md).
std::vector<std::string> ImitationTaskNames() {
  std::vector<std::string> names;
  for (const std::string& t : RegisteredTaskNames()) {
    if (LoadTaskConfig(t).robot.kind != "none" && t != "reach") names.push_back(t);
  }
  return names;
}

// Every shipped suite plans completely (schema, tasks and modes, registered policies, configs, bases,
// cycles) and the three of the issue have their stated shape.
TEST(ShippedSuitesTest, EveryShippedSuitePlansAndQuickStandardFullHaveTheirShape) {
  for (const std::string& name : ShippedSuiteNames()) {
    if (LoadSuiteConfig(name).is_rl()) continue;  // the RL suites: tests/apps/rl_suite_test.cc
    EXPECT_NO_THROW(PlanSuite(LoadSuiteConfig(name))) << name;
    // Every shipped suite has both reference rows, evaluated on the test seeds; the tuning suites (budgets:
    // rule 4; tune_diffusion_lr: rule 1) evaluate on the validation seeds only.
    const SuitePlan plan = PlanSuite(LoadSuiteConfig(name));
    std::set<std::string> kinds;
    for (const SuitePolicyConfig& p : plan.suite.policies) kinds.insert(p.policy);
    EXPECT_TRUE(kinds.count("noop") && kinds.count("expert")) << name;
    EXPECT_EQ(plan.suite.eval_split, (name == "budgets" || name == "tune_diffusion_lr") ? EvalSplit::kValidation : EvalSplit::kTest) << name;
    // Rule 5 holds for every shipped suite (the planner enforced it above).
    EXPECT_TRUE(plan.suite.same_control) << name;
  }
  // Rule 2: the quick and standard suites evaluate during training, on validation seeds.
  for (const char* name : {"quick", "standard"}) {
    const SuitePlan plan = PlanSuite(LoadSuiteConfig(name));
    for (const CellSpec& c : plan.cells) {
      EXPECT_EQ(c.validation_eval.enabled(), c.policy != "noop" && c.policy != "expert") << c.id;
    }
  }
  const SuitePlan quick = PlanSuite(LoadSuiteConfig("quick"));
  std::vector<std::string> quick_tasks;
  for (const TaskConfig& t : quick.tasks) quick_tasks.push_back(t.name);
  EXPECT_EQ(quick_tasks, (std::vector<std::string>{"lift_cube", "push_t"}));
  for (const SuiteTaskConfig& t : quick.suite.tasks)
    EXPECT_EQ(t.observations, std::vector<std::string>{"state"});
  EXPECT_EQ(quick.suite.seeds.size(), 1u);
  // The cell counts of tasks/suites/README.md (reference rows: one cell per task and mode).
  std::map<std::string, std::size_t> cells;
  for (const std::string& name : ShippedSuiteNames()) {
    if (!LoadSuiteConfig(name).is_rl()) cells[name] = PlanSuite(LoadSuiteConfig(name)).cells.size();
  }
  EXPECT_EQ(cells, (std::map<std::string, std::size_t>{{"baselines", 26}, {"budgets", 32}, {"claims", 124}, {"faithful", 10},
                                                       {"full", 525},
                                                       {"observations", 30}, {"perception", 38}, {"quick", 12}, {"standard", 210},
                                                       {"tune_diffusion_lr", 24}}));

  const SuitePlan standard = PlanSuite(LoadSuiteConfig("standard"));
  std::set<std::string> standard_tasks;
  for (const TaskConfig& t : standard.tasks) standard_tasks.insert(t.name);
  for (const std::string& t : ImitationTaskNames()) EXPECT_TRUE(standard_tasks.count(t)) << t;
  EXPECT_EQ(standard.suite.seeds.size(), 5u);  // rule 8: at least 5 training seeds
  for (const SuiteTaskConfig& t : standard.suite.tasks) {
    EXPECT_EQ(t.observations.size(), 1u);
    EXPECT_EQ(*t.eval_episodes, 50);
  }

  // The claims suite trains its BC, Diffusion, Residual+BC and DiffTOP+BC exactly as the standard suite
  // does (tasks/suites/claims.yaml): the same cells, so their tables compare and one run's cells serve both.
  const SuitePlan claims = PlanSuite(LoadSuiteConfig("claims"));
  std::map<std::string, std::string> standard_fingerprints;
  for (const CellSpec& c : standard.cells) standard_fingerprints[c.id] = c.fingerprint;
  int shared = 0;
  for (const CellSpec& c : claims.cells) {
    if (c.policy == "bc" || c.policy == "diffusion" || c.policy == "residual+bc" || c.policy == "difftop+bc") {
      EXPECT_EQ(c.fingerprint, standard_fingerprints[c.id]) << c.id;
      ++shared;
    }
    if (c.policy == "difftop_zero_init" || c.policy == "bc_4k") {
      EXPECT_EQ(c.task, "lift_cube") << c.id;
    }
  }
  EXPECT_EQ(shared, 2 * 4 * 5);

  const SuitePlan full = PlanSuite(LoadSuiteConfig("full"));
  std::set<std::string> full_tasks;
  for (const SuiteTaskConfig& t : full.suite.tasks) {
    EXPECT_EQ(t.observations, (std::vector<std::string>{"state", "rgb", "pointcloud"}));
    EXPECT_EQ(*t.eval_episodes, 100);
  }
  for (const TaskConfig& t : full.tasks) full_tasks.insert(t.name);
  for (const std::string& t : ImitationTaskNames()) EXPECT_TRUE(full_tasks.count(t)) << t;
  EXPECT_EQ(full.suite.seeds.size(), 3u);
}

}  // namespace
}  // namespace difftop
