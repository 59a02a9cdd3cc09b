#pragma once
/// Benchmark suites: the typed YAML schema of tasks/suites/*.yaml, its validation, and the plan of work
/// it expands into (demonstration sets and cells). apps/runner.h runs a plan; the schema and the cell
/// rules are documented there and in tasks/suites/README.md.
///
///   SuitePlan plan = PlanSuite(LoadSuiteConfig("quick"));   // every error is a located ConfigError
///   for (const CellSpec& c : plan.cells) std::cout << c.id << "\n";   // lift_cube/state/bc/seed0 ...
///
/// A suite file (every key but name, tasks and policies is optional; defaults are the struct's):
///
///   name: quick
///   description: A few tasks and policies in about 20 minutes on 2 cores.
///   tasks:                               # registered names or task YAML paths, in row order
///     - {task: lift_cube}
///     - {task: push_t, demos: 50, eval_episodes: 20, observations: [state], steps: {bc: 2000}}
///   observations: [state]                # default observation modes of a task
///   seeds: [0]                           # training seeds (train.seed of every policy)
///   demos: 30                            # demonstrations per task (default: the task's demos.episodes)
///   eval_split: test                     # test (the task's eval split) or validation (docs/protocol.md)
///   eval_episodes: 20                    # default: the split's episodes
///   policies:                            # columns, in order
///     - {name: bc, steps: 1000}
///     - {name: residual+bc, policy: residual, base: bc}
///     - {name: bc_4k, policy: bc, steps: 4000, tasks: [lift_cube], ablation: true}   # only on lift_cube
///     - {name: noop}                     # reference rows: untrained (apps/reference_policies.h), one
///     - {name: expert}                   #   cell per (task, mode)
///   comparisons: [{a: residual+bc, b: bc}]   # paired differences in the report (apps/report.h)
///   validation_eval: {every_steps: 250, episodes: 10}   # evaluation during training (validation seeds)
///   validation_mean_last: 3              # the report's checkpoint-rule column
///   same_control: true                   # chunked non-ablation entries: one horizon and replan rate
///
/// RL suites: a suite with an `rl:` section (RlSuiteConfig) plans RL cells instead (apps/rl_cell.h: each a
/// `difftop rl` run; docs/rl.md "RL suites"): the entries of `policies` are agents of RlAgentKinds() (kind
/// `policy`, default the name; `config` default rl/configs/<kind>.yaml; `steps` the environment steps,
/// required here or in a task's `steps`; `set` rl.* overrides), a task may carry `set` (task.* and rl.*, for
/// its cells only; refused in imitation suites), the suite's `set` takes task.* and rl.*, `eval_episodes`
/// is the final evaluation's count of test seeds (default 10), and rl.report_steps the report's columns.
/// The planner also validates these completely before any work (RlSuitePlanner in suite.cc: agents,
/// configs loaded with their overrides, modes state / rgb offered by the task, steps, seed counts, report
/// steps on the loop's evaluation steps) and refuses the imitation-only keys (demos, base, comparisons,
/// validation_eval, same_control, eval_split other than test, eval_seed_start, stop_after_success_steps,
/// ablation). Cells: "<task>/<obs>/<agent>/seed<k>", CellSpec::rl set, no demonstrations.
///
/// Paths (task YAMLs, policy configs) are absolute, or relative to the suite file's directory, or
/// relative to the repository root, tried in that order.
///
/// Validation happens entirely at load time, before any work: unknown keys (the typed schema), unknown
/// tasks (each task config is fully loaded), unknown policy kinds (the policy registry), observation
/// modes a task does not offer, missing policy configs, bases that name no entry, dependency cycles,
/// bases that do not run where their dependents do, duplicate names, reference rows given a config, base
/// or steps (or used as a base), comparisons that name no entry, demonstration seeds that reach the
/// task's validation or test seeds, evaluation seeds that reach the demonstrations or the split that
/// `eval_split` does not name, in-training evaluations (`validation_eval`) with more episodes than the
/// validation range holds or seeds that reach the demonstration or test seeds, entry `set` values that are
/// not policy.* or do not fit the entry's config, and, with `same_control: true`, chunked non-ablation
/// entries whose horizon or n_action_steps differ (docs/protocol.md). Messages start with "<suite file>:<line>:<col>: ". A suite built in code
/// is first checked against the schema's constraints (CheckValid: std::invalid_argument naming the field).

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "apps/evaluate.h"
#include "core/errors.h"
#include "core/limits.h"
#include "core/yaml_io.h"
#include "envs/task_config.h"
#include "learning/trainer.h"

namespace difftop {

/// The checkpoint of a training run that is evaluated: kLast, the weights at the end of training (no
/// selection on evaluation episodes).
enum class CheckpointRule { kLast };
DIFFTOP_ENUM_NAMES(CheckpointRule, {CheckpointRule::kLast, "last"})

/// One row of the suite.
struct SuiteTaskConfig {
  /// A registered task name (tasks/configs/<name>.yaml) or the path of a task YAML.
  std::string task;
  /// Observation modes (columns) of this task; empty: the suite's `observations`.
  std::vector<std::string> observations;
  /// Overrides of the suite-wide defaults for this task.
  std::optional<int> demos;
  std::optional<int> eval_episodes;
  std::optional<int64_t> eval_seed_start;
  /// Per policy entry (by name): train.steps on this task, overriding the entry's `steps` (e.g. fewer
  /// steps where an image or point-cloud encoder makes each step costly).
  std::map<std::string, int64_t> steps;
  /// RL suites only: overrides of this task's cells, "task.<path>=<value>" (its task config) and
  /// "rl.<path>=<value>" (every agent's RL config on it, e.g. rl.loop.action_repeat=8), applied after the
  /// entry's `set` and before the suite's.
  std::optional<std::vector<std::string>> set;
  SourceLocation where;  // where the entry was written (not serialized)

  template <class A>
  void Serialize(A* a) {
    a->Location(&where);
    a->Visit("task", &task, Constraint::NonEmpty());
    a->Visit("observations", &observations, Constraint::OneOf({"state", "rgb", "pointcloud"}));
    a->Visit("demos", &demos, Constraint::Range(1, limits::kMaxEpisodes));
    a->Visit("eval_episodes", &eval_episodes, Constraint::Range(1, limits::kMaxEpisodes));
    a->Visit("eval_seed_start", &eval_seed_start, Constraint::NonNegative());
    a->Visit("steps", &steps, Constraint::Range(1, limits::kMaxTrainSteps));
    a->Visit("set", &set);
    a->Require(!task.empty(), "missing key 'task' (a registered task name or the path of a task YAML)");
  }
};

/// One policy entry (a column label; the same kind may appear under several names).
struct SuitePolicyConfig {
  /// Column label, unique in the suite: letters, digits and _ . + - (e.g. "difftop+bc").
  std::string name;
  /// Registry kind (apps/policies.h); empty: `name`.
  std::string policy;
  /// Policy YAML; empty: the policy's default config (baselines/configs/<kind>.yaml, else
  /// policy/configs/<kind>.yaml).
  std::string config;
  /// Name of another entry whose trained checkpoint (same task, observation mode and seed) is this
  /// policy's frozen base (TrainRequest::base_dir); empty: none. Dependencies run first.
  std::string base;
  /// Override of train.steps (a cosine schedule follows); empty: the config's.
  std::optional<int64_t> steps;
  /// Observation modes this policy runs on (a filter on each task's modes); empty: all of them.
  std::vector<std::string> observations;
  /// Tasks this policy runs on (a filter on the suite's tasks, by task name, e.g. [lift_cube]); empty:
  /// every task. An ablation that is affordable on one task only names it here.
  std::vector<std::string> tasks;
  /// Overrides of this entry's policy config, "policy.<path>=<value>" (core/yaml_merge.h), applied before
  /// the suite's `set` (and `difftop bench --set`), e.g. [policy.n_action_steps=8].
  std::vector<std::string> set;
  /// The in-training evaluation of this entry's cells; empty: the suite's `validation_eval`.
  std::optional<ValidationEvalConfig> validation_eval;
  /// An ablation entry (e.g. another replan rate): not held to `same_control`.
  bool ablation = false;
  SourceLocation where;

  template <class A>
  void Serialize(A* a) {
    a->Location(&where);
    a->Visit("name", &name, Constraint::NonEmpty());
    a->Visit("policy", &policy);
    a->Visit("config", &config);
    a->Visit("base", &base);
    a->Visit("steps", &steps, Constraint::Range(1, limits::kMaxTrainSteps));
    a->Visit("observations", &observations, Constraint::OneOf({"state", "rgb", "pointcloud"}));
    a->Visit("tasks", &tasks);
    a->Visit("set", &set);
    a->Visit("validation_eval", &validation_eval);
    a->Visit("ablation", &ablation);
    a->Require(!name.empty(), "missing key 'name' (the column label of the policy, e.g. name: bc)");
  }
};

/// A paired comparison the report computes: entry `a` minus entry `b` (policy entry names).
struct SuiteComparison {
  std::string a, b;
  SourceLocation where;
  template <class A>
  void Serialize(A* ar) {
    ar->Location(&where);
    ar->Visit("a", &a, Constraint::NonEmpty());
    ar->Visit("b", &b, Constraint::NonEmpty());
    ar->Require(!a.empty() && !b.empty(), "a comparison needs both entries: {a: difftop+bc, b: bc}");
  }
};

/// The `rl:` section of a suite: its presence makes the suite an RL suite (see the file comment).
struct RlSuiteConfig {
  /// Environment steps at which the report tabulates the in-training evaluations (validation seeds):
  /// ascending; each must be a multiple of loop.eval_every of every cell that trains that long.
  std::vector<int64_t> report_steps;
  SourceLocation where;

  template <class A>
  void Serialize(A* a) {
    a->Location(&where);
    a->Visit("report_steps", &report_steps, Constraint::Range(1, limits::kMaxTrainSteps));
  }
};

struct SuiteConfig {
  std::string name;
  std::string description;
  std::vector<SuiteTaskConfig> tasks;
  /// Default observation modes of every task.
  std::vector<std::string> observations = {"state"};
  std::vector<SuitePolicyConfig> policies;
  /// Training seeds: every (task, mode, policy) cell is trained once per seed.
  std::vector<uint64_t> seeds = {0};
  /// Demonstrations per task (seeds demos.seed_start + 0..n-1 of the task); empty: demos.episodes.
  std::optional<int> demos;
  /// The seed range the cells are evaluated on (docs/protocol.md): test (the task's `eval` split, the only
  /// one a table may report) or validation (the task's `validation` split, for suites that tune or choose
  /// anything). The planner refuses evaluation seeds that reach the other split or the demonstrations.
  EvalSplit eval_split = EvalSplit::kTest;
  /// Evaluation episodes per cell and their first seed; empty: the eval_split's.
  std::optional<int> eval_episodes;
  std::optional<int64_t> eval_seed_start;
  /// Paired comparisons of the report (apps/report.h): per training seed, a's success rate minus b's.
  std::vector<SuiteComparison> comparisons;
  /// End an evaluation episode once success held this many steps (0: run the whole horizon).
  int stop_after_success_steps = 0;
  /// Rollout videos per cell (the first k evaluation episodes, MP4 from the task's first camera).
  int videos = 2;
  /// The checkpoint that is evaluated.
  CheckpointRule checkpoint = CheckpointRule::kLast;
  /// Evaluation during training (docs/protocol.md rule 2) of every trained cell, on the first `episodes`
  /// seeds of the task's validation range every `every_steps` steps and at the last step (0: off);
  /// an entry's `validation_eval` overrides it. Logged to the cell's train_log.jsonl; the report draws
  /// the learning curves (curves/) and the validation column from it.
  ValidationEvalConfig validation_eval;
  /// The report's checkpoint-rule column: the mean of each seed's last this many in-training
  /// evaluations, averaged over seeds (docs/protocol.md rule 3).
  int validation_mean_last = 3;
  /// Rule 5 (docs/protocol.md): every chunked (horizon > 1) entry that is not an `ablation` must have the
  /// same horizon and n_action_steps (a Residual has its base's); the planner refuses the suite otherwise.
  bool same_control = false;
  /// The success definition of the tables.
  SuccessMetric success = SuccessMetric::kSuccessOnce;
  /// Overrides applied to every cell (`difftop bench --set` appends to them): "task.<path>=<value>" to
  /// every task config, "policy.<path>=<value>" to every entry's policy config (core/yaml_merge.h).
  std::vector<std::string> set;
  /// Present: an RL suite (cells are `difftop rl` runs; see the file comment).
  std::optional<RlSuiteConfig> rl;
  std::string source_file;  // the file it came from (not serialized)
  bool is_rl() const { return rl.has_value(); }

  template <class A>
  void Serialize(A* a) {
    a->Visit("name", &name, Constraint::NonEmpty());
    a->Visit("description", &description);
    a->Visit("tasks", &tasks, Constraint::NonEmpty());
    a->Visit("observations", &observations, Constraint::OneOf({"state", "rgb", "pointcloud"}));
    a->Visit("policies", &policies, Constraint::NonEmpty());
    a->Visit("seeds", &seeds, Constraint::NonEmpty());
    a->Visit("demos", &demos, Constraint::Range(1, limits::kMaxEpisodes));
    a->Visit("eval_split", &eval_split);
    a->Visit("eval_episodes", &eval_episodes, Constraint::Range(1, limits::kMaxEpisodes));
    a->Visit("eval_seed_start", &eval_seed_start, Constraint::NonNegative());
    a->Visit("comparisons", &comparisons);
    a->Visit("stop_after_success_steps", &stop_after_success_steps, Constraint::Range(0, limits::kMaxHorizonSteps));
    a->Visit("videos", &videos, Constraint::Range(0, limits::kMaxEpisodes));
    a->Visit("checkpoint", &checkpoint);
    a->Visit("validation_eval", &validation_eval);
    a->Visit("validation_mean_last", &validation_mean_last, Constraint::Range(1, 1000));
    a->Visit("same_control", &same_control);
    a->Visit("success", &success);
    a->Visit("set", &set);
    a->Visit("rl", &rl);
    a->Require(!name.empty(), "missing key 'name' (every suite names itself: name: <suite>)");
    a->Require(!tasks.empty(), "missing key 'tasks' (e.g. tasks: [{task: lift_cube}])");
    a->Require(!policies.empty(), "missing key 'policies' (e.g. policies: [{name: bc}])");
  }
};

/// A shipped suite name ("quick" -> <root>/tasks/suites/quick.yaml) or the path of a suite YAML.
/// ConfigError (at "--suite") for an unknown name, listing the shipped ones.
std::string ResolveSuitePath(const std::string& name_or_path);
/// Names of the shipped suites (tasks/suites/*.yaml), sorted.
std::vector<std::string> ShippedSuiteNames();

/// Parses a suite file into the typed struct (unknown keys and bad values are located ConfigErrors).
/// Names (tasks, policies, bases) are checked by PlanSuite.
SuiteConfig LoadSuiteConfig(const std::string& name_or_path);
SuiteConfig LoadSuiteConfigFromString(const std::string& yaml, const std::string& file);

/// The version of the demonstration recording in the demo cache key: bump it when a change to the code
/// (the experts, the recorder, the file layout) changes what a recorded file holds, so that cached files
/// are recorded again.
inline constexpr int kDemoCacheVersion = 1;

/// A set of demonstrations shared by every cell of a (task, observation mode).
struct DemosSpec {
  std::string id;         // "<task>/<obs>"
  std::string task_path;  // resolved path of the task YAML
  std::string task;       // the task's name
  std::string obs;
  int episodes = 0;
  std::vector<std::string> set;  // the suite's task.* overrides
  /// Relative to the output directory: demos/<task>-<obs>-n<episodes>-<16 hex digits>.h5, the digits
  /// hashing the resolved task config, the mode and the count (a changed task never reuses a file).
  std::string file;
  /// Digest of everything that makes the file's content: the resolved task config, the demonstration
  /// seeds, the mode, the count and the recorder's version (kDemoCacheVersion). Stored in the file
  /// (/data.attrs['cache_key']); the runner reuses a cached file only when it matches and the file
  /// verifies (apps/runner.h).
  std::string cache_key;

  template <class A>
  void Serialize(A* a) {
    a->Visit("id", &id);
    a->Visit("task_path", &task_path);
    a->Visit("task", &task);
    a->Visit("obs", &obs);
    a->Visit("episodes", &episodes);
    a->Visit("set", &set);
    a->Visit("file", &file);
    a->Visit("cache_key", &cache_key);
  }
};

/// One cell: (task, observation mode, policy entry, training seed). Everything a worker needs; written
/// to <out>/cells/<id>/cell.yaml, and a pure function of the suite and the task / policy configs.
struct CellSpec {
  std::string id;  // "<task>/<obs>/<policy>/seed<seed>"; also its directory under <out>/cells/
  std::string task_path;
  std::string task;
  std::string obs;
  std::string policy;         // entry name (the column label)
  std::string policy_kind;    // registry kind
  std::string policy_config;  // resolved path; empty: the kind's default config
  std::vector<std::string> set;  // the suite's overrides (task.* and policy.*), applied by the worker
  std::optional<int64_t> steps;
  uint64_t train_seed = 0;
  std::string base;        // base entry name; empty: none
  std::string base_cell;   // id of the base cell
  std::string demos;       // id of the DemosSpec
  std::string demos_file;  // relative to the output directory
  int demos_episodes = 0;
  EvalSplit eval_split = EvalSplit::kTest;  // the split the evaluation seeds belong to
  int64_t eval_seed_start = 0;
  int eval_episodes = 0;
  /// The seeds any evaluation during training (or selection) may use: the task's validation split.
  /// RunCell refuses a spec whose range, or whose in-training evaluation seeds, reach the demonstration
  /// or test seeds (CheckTuningSeeds).
  int64_t validation_seed_start = 0;
  int validation_episodes = 0;
  /// The in-training evaluation (the entry's or the suite's validation_eval; off for a reference row).
  ValidationEvalConfig validation_eval;
  int stop_after_success_steps = 0;
  int videos = 0;
  /// 16 hex digits hashing every input that determines the cell's results: the resolved task config,
  /// the mode, the policy kind and its config file's text, steps, seed, the demonstrations, the
  /// evaluation seeds and rule, and the base cell's fingerprint. --resume reuses a finished cell only
  /// when its stored fingerprint is this one.
  std::string fingerprint;
  /// Present and true: a cell of an RL suite, a `difftop rl` run (apps/rl_cell.h): policy_kind is the
  /// agent, policy_config the RL config, steps the environment steps, set its task.* and rl.* overrides,
  /// eval_seed_start / eval_episodes the final evaluation's test seeds. Absent for imitation cells.
  std::optional<bool> rl;
  bool is_rl() const { return rl.value_or(false); }

  template <class A>
  void Serialize(A* a) {
    a->Visit("id", &id);
    a->Visit("task_path", &task_path);
    a->Visit("task", &task);
    a->Visit("obs", &obs);
    a->Visit("policy", &policy);
    a->Visit("policy_kind", &policy_kind);
    a->Visit("policy_config", &policy_config);
    a->Visit("set", &set);
    a->Visit("steps", &steps);
    a->Visit("train_seed", &train_seed);
    a->Visit("base", &base);
    a->Visit("base_cell", &base_cell);
    a->Visit("demos", &demos);
    a->Visit("demos_file", &demos_file);
    a->Visit("demos_episodes", &demos_episodes);
    a->Visit("eval_split", &eval_split);
    a->Visit("eval_seed_start", &eval_seed_start);
    a->Visit("eval_episodes", &eval_episodes);
    a->Visit("validation_seed_start", &validation_seed_start);
    a->Visit("validation_episodes", &validation_episodes);
    a->Visit("validation_eval", &validation_eval);
    a->Visit("stop_after_success_steps", &stop_after_success_steps);
    a->Visit("videos", &videos);
    a->Visit("fingerprint", &fingerprint);
    a->Visit("rl", &rl);
  }
};

struct SuitePlan {
  /// The resolved suite: task paths and policy configs resolved, every task's modes, demos and eval
  /// settings filled in, policy kinds set (written to <out>/suite.yaml).
  SuiteConfig suite;
  std::vector<TaskConfig> tasks;  // resolved task configs, in suite order
  std::vector<DemosSpec> demos;   // in suite order (task, then mode)
  /// Cells in suite order: task, observation mode (the task's order), policy entry (the suite's
  /// order, whatever the dependencies), training seed. The order of episodes.jsonl and of the tables.
  std::vector<CellSpec> cells;
};

/// Validates `suite` completely (see the file comment) and expands it. Every error is a ConfigError
/// located in the suite file, except std::invalid_argument from CheckValid for a suite built in code that
/// breaks the schema's constraints.
SuitePlan PlanSuite(const SuiteConfig& suite);

/// 64-bit FNV-1a of `text` as 16 lowercase hex digits (stable across platforms and runs).
std::string Fingerprint(const std::string& text);

}  // namespace difftop
