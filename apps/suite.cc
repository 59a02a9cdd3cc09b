#include "apps/suite.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>

#include "apps/policies.h"
#include "apps/reference_policies.h"
#include "learning/trainer.h"
#include "core/demo_file.h"
#include "core/format.h"
#include "core/paths.h"
#include "core/yaml_merge.h"
#include "rl/rl_config.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

namespace fs = std::filesystem;

bool Contains(const std::vector<std::string>& v, const std::string& x) {
  return std::find(v.begin(), v.end(), x) != v.end();
}

// Names that become directory and column names: letters, digits and _ . + -, not "." or "..".
bool IsSafeName(const std::string& s) {
  if (s.empty() || s == "." || s == "..") return false;
  for (char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
                    c == '.' || c == '+' || c == '-';
    if (!ok) return false;
  }
  return true;
}

// Absolute; else relative to the suite's directory; else relative to the repository root.
std::string ResolveSuiteRelative(const std::string& ref, const std::string& suite_dir,
                                 const SourceLocation& where, const std::string& what) {
  std::vector<std::string> tried;
  if (fs::path(ref).is_absolute()) {
    tried.push_back(ref);
  } else {
    tried.push_back((fs::path(suite_dir) / ref).string());
    tried.push_back((fs::path(RepoRoot()) / ref).string());
  }
  for (const std::string& t : tried) {
    if (FileExists(t)) return fs::absolute(t).lexically_normal().string();
  }
  throw ConfigError(where,
                    what + ": file '" + ref + "' not found (looked in: " + Join(tried) +
                        "; paths are relative to the suite file's directory or to the repository root)");
}

std::string Hex64(uint64_t h) {
  char buf[17];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

// A set of names given twice: "<what> lists '<name>' twice".
void CheckNoRepeats(const std::vector<std::string>& names, const SourceLocation& where,
                    const std::string& what) {
  std::set<std::string> seen;
  for (const std::string& m : names) {
    if (!seen.insert(m).second) throw ConfigError(where, what + " lists '" + m + "' twice");
  }
}

// The suite's name names a directory; no training seed twice.
void CheckSuiteNameAndSeeds(const SuiteConfig& suite, const std::string& file) {
  const SourceLocation top{file, 1, 1};
  if (!IsSafeName(suite.name)) {
    throw ConfigError(top, "suite name '" + suite.name +
                               "' must use only letters, digits and _ . + - (it names the output directory)");
  }
  std::set<uint64_t> seen;
  for (uint64_t s : suite.seeds) {
    if (!seen.insert(s).second)
      throw ConfigError(top, "seeds lists training seed " + std::to_string(s) + " twice");
  }
}

// Every name in an entry's `tasks` filter is one of the suite's tasks (`task_index`: name -> index).
void CheckEntryTaskFilters(const SuiteConfig& suite, const std::map<std::string, std::size_t>& task_index) {
  std::vector<std::string> names;
  for (const auto& entry : task_index) names.push_back(entry.first);
  for (std::size_t k = 0; k < suite.policies.size(); ++k) {
    const SuitePolicyConfig& p = suite.policies[k];
    CheckNoRepeats(p.tasks, p.where, "policies[" + std::to_string(k) + "] (" + p.name + ").tasks");
    for (const std::string& t : p.tasks) {
      if (!task_index.count(t)) {
        throw ConfigError(p.where, "policies[" + std::to_string(k) + "] (" + p.name + ").tasks: '" + t +
                                       "' is not a task of this suite (its tasks: " + Join(names) +
                                       "); name a task listed under `tasks:`");
      }
    }
  }
}

// A task of the suite, loaded: its config, the file it came from and its resolved YAML (which enters the
// demonstration files' names and the fingerprints).
struct ResolvedTask {
  TaskConfig config;
  std::string path;
  std::string yaml;
};

// Validates a suite and expands it (PlanSuite). The steps, in order: the suite's name and seeds; every
// policy entry (name, kind, config), then every entry's base (exists, no cycle); then task by task: the
// task config, its modes and per-entry steps, its seed splits and bases, and its demonstration sets and
// cells. Every step throws a ConfigError located in the suite file.
class SuitePlanner {
 public:
  explicit SuitePlanner(const SuiteConfig& suite);
  SuitePlan Plan();

 private:
  void CheckNameAndSeeds() const;
  void CheckOverridesApply() const;
  void CheckComparisons() const;
  void CheckReferenceEntry(std::size_t i) const;
  void ResolvePolicy(std::size_t i);
  void CheckBase(std::size_t i) const;
  std::vector<std::string> PolicyOverrides(std::size_t k) const;
  ValidationEvalConfig ValidationEvalOf(std::size_t k) const;
  std::optional<ChunkControl> ControlOfEntry(std::size_t k) const;
  void CheckSameControl() const;
  void CheckValidationEval(const TaskConfig& task, const std::string& what) const;
  ResolvedTask ResolveTask(std::size_t i);
  void CheckTaskModesAndSteps(const SuiteTaskConfig& t, const TaskConfig& task,
                              const std::string& what) const;
  void CheckSeedSplits(const SuiteTaskConfig& t, const TaskConfig& task, const std::string& what) const;
  void CheckBasesRunWhereDependentsDo(const SuiteTaskConfig& t, const TaskConfig& task) const;
  void ExpandTaskMode(const SuiteTaskConfig& t, const ResolvedTask& task, const std::string& mode);
  std::string CellFingerprint(const SuiteTaskConfig& t, const ResolvedTask& task, const std::string& mode,
                              const DemosSpec& demos, std::size_t k, uint64_t seed,
                              std::map<std::string, std::string>* memo) const;
  std::optional<int64_t> StepsOf(const SuiteTaskConfig& t, std::size_t k) const;
  std::string EntryNames() const;

  SuitePlan plan_;
  SuiteConfig& suite_;  // plan_.suite, resolved in place
  std::string file_;
  std::string suite_dir_;
  std::map<std::string, std::size_t> policy_index_;
  std::map<std::string, std::size_t> task_index_;
  std::vector<std::string> config_texts_;  // of every entry's policy config (part of every fingerprint)
};

// A policy entry runs on (task, mode): its `tasks` and `observations` filters.
bool RunsOn(const SuitePolicyConfig& p, const std::string& task, const std::string& mode) {
  return (p.tasks.empty() || Contains(p.tasks, task)) &&
         (p.observations.empty() || Contains(p.observations, mode));
}

SuitePlanner::SuitePlanner(const SuiteConfig& suite)
    : plan_{suite, {}, {}, {}},
      suite_(plan_.suite),
      file_(suite.source_file.empty() ? "<suite>" : suite.source_file),
      suite_dir_(suite.source_file.empty() ? "." : DirName(suite.source_file)) {}

SuitePlan SuitePlanner::Plan() {
  CheckNameAndSeeds();
  for (std::size_t i = 0; i < suite_.policies.size(); ++i) ResolvePolicy(i);
  for (std::size_t i = 0; i < suite_.policies.size(); ++i) CheckBase(i);
  for (const SuitePolicyConfig& p : suite_.policies)
    config_texts_.push_back(p.config.empty() ? "" : ReadFile(p.config));
  CheckOverridesApply();
  CheckComparisons();
  if (suite_.same_control) CheckSameControl();
  for (std::size_t i = 0; i < suite_.tasks.size(); ++i) {
    const ResolvedTask task = ResolveTask(i);
    for (const std::string& mode : suite_.tasks[i].observations) ExpandTaskMode(suite_.tasks[i], task, mode);
  }
  CheckEntryTaskFilters(suite_, task_index_);
  return std::move(plan_);
}

void SuitePlanner::CheckNameAndSeeds() const { CheckSuiteNameAndSeeds(suite_, file_); }

// The suite's --set values are well formed, and the policy.* ones apply to every entry's config (the
// task.* ones are checked as each task loads). Errors name the flag and the entry.
void SuitePlanner::CheckOverridesApply() const {
  CheckOverrides(suite_.set, {"task", "policy"});
  if (OverridesOf(suite_.set, "policy").empty()) return;
  for (std::size_t i = 0; i < suite_.policies.size(); ++i) {
    const SuitePolicyConfig& p = suite_.policies[i];
    if (IsReferenceKind(p.policy)) continue;  // no config
    try {
      Policies().ResolvedConfigYaml(p.policy, p.config, PolicyOverrides(i));
    } catch (const InputError& e) {
      throw ConfigError(e.where(), "policies[" + std::to_string(i) + "] (" + p.name + ", " + p.config +
                                       "): " + e.message());
    }
  }
}

// Entry i: a safe, unique name; a registered kind (default: the name); its config (default: the kind's
// shipped config, resolved here so that its text enters the fingerprints and suite.yaml names it).
void SuitePlanner::ResolvePolicy(std::size_t i) {
  SuitePolicyConfig& p = suite_.policies[i];
  const std::string what = "policies[" + std::to_string(i) + "]";
  if (!IsSafeName(p.name)) {
    throw ConfigError(p.where,
                      what + ".name '" + p.name +
                          "' must use only letters, digits and _ . + - (it names columns and directories)");
  }
  if (!policy_index_.emplace(p.name, i).second) {
    throw ConfigError(p.where, what + ".name: policy entry '" + p.name + "' is listed twice (also policies[" +
                                   std::to_string(policy_index_[p.name]) + "])");
  }
  if (p.policy.empty()) p.policy = p.name;
  if (IsReferenceKind(p.policy)) return CheckReferenceEntry(i);
  if (Policies().Find(p.policy) == nullptr) {
    throw ConfigError(p.where, what + " (" + p.name + "): unknown policy '" + p.policy +
                                   "' (registered: " + Join(Policies().names()) + "; reference rows: " +
                                   Join(ReferenceKinds()) +
                                   "; set `policy:` to one of them when `name` is a column label)");
  }
  if (p.config.empty()) {
    // The kind's default config (its registry entry's). Resolved here so that its text enters the
    // fingerprints and suite.yaml names it.
    p.config = Policies().DefaultConfigPath(p.policy);
    if (!FileExists(p.config)) {
      throw ConfigError(p.where, what + " (" + p.name + "): policy '" + p.policy + "' has no default config at " +
                                     p.config + "; set `config:`");
    }
  } else {
    p.config = ResolveSuiteRelative(p.config, suite_dir_, p.where, what + ".config");
  }
  const PolicyEntry& entry = Policies().Get(p.policy);
  entry.resolve_config(Policies(), p.config, {});  // loads and checks the whole config, before any work starts
  CheckNoRepeats(p.observations, p.where, what + ".observations");
  for (const std::string& o : p.set) {
    if (!o.starts_with("policy.")) {
      throw ConfigError(p.where, what + " (" + p.name + ").set: '" + o +
                                     "' is not a policy override (an entry's `set` takes policy.<path>=<value>; "
                                     "task overrides go in the suite's `set`)");
    }
  }
  try {
    CheckOverrides(p.set, {"policy"});
    entry.resolve_config(Policies(), p.config, p.set);
  } catch (const InputError& e) {
    throw ConfigError(p.where, what + " (" + p.name + ").set: " + e.message());
  }
}

// The policy.* overrides of entry k: its own `set`, then the suite's (and --set), which win.
std::vector<std::string> SuitePlanner::PolicyOverrides(std::size_t k) const {
  std::vector<std::string> all = suite_.policies[k].set;
  for (const std::string& o : OverridesOf(suite_.set, "policy")) all.push_back(o);
  return all;
}

// The in-training evaluation of entry k's cells: its own, else the suite's; off for a reference row.
ValidationEvalConfig SuitePlanner::ValidationEvalOf(std::size_t k) const {
  const SuitePolicyConfig& p = suite_.policies[k];
  if (IsReferenceKind(p.policy)) return {};
  ValidationEvalConfig v = p.validation_eval.value_or(suite_.validation_eval);
  if (v.where.file.empty()) v.where = p.validation_eval ? p.where : SourceLocation{file_, 1, 1};
  return v;
}

// Entry k's receding-horizon control (a Residual's is its base's); nullopt for a reference row.
std::optional<ChunkControl> SuitePlanner::ControlOfEntry(std::size_t k) const {
  const SuitePolicyConfig& p = suite_.policies[k];
  if (IsReferenceKind(p.policy)) return std::nullopt;
  const std::optional<ChunkControl> own = Policies().Get(p.policy).control(Policies(), p.config, PolicyOverrides(k));
  if (own || p.base.empty()) return own;
  return ControlOfEntry(policy_index_.at(p.base));
}

std::string ControlText(const ChunkControl& c) {
  return "horizon " + std::to_string(c.horizon) + ", n_action_steps " + std::to_string(c.n_action_steps);
}

// same_control (docs/protocol.md rule 5): every chunked entry that is not an ablation executes the same
// chunk: one horizon and one number of actions per replan. The first such entry sets the control.
void SuitePlanner::CheckSameControl() const {
  std::optional<std::size_t> first;
  ChunkControl want;
  for (std::size_t k = 0; k < suite_.policies.size(); ++k) {
    const SuitePolicyConfig& p = suite_.policies[k];
    const std::optional<ChunkControl> c = ControlOfEntry(k);
    if (p.ablation || !c || !c->chunked()) continue;
    if (!first) {
      first = k;
      want = *c;
      continue;
    }
    if (*c == want) continue;
    const SuitePolicyConfig& f = suite_.policies[*first];
    throw ConfigError(p.where, "policies[" + std::to_string(k) + "] (" + p.name + ") executes " + ControlText(*c) +
                                   " but policies[" + std::to_string(*first) + "] (" + f.name + ") executes " +
                                   ControlText(want) +
                                   ": with same_control: true every chunked headline entry must use the same "
                                   "horizon and n_action_steps; give it " + ControlText(want) +
                                   " (an entry's set: [policy.horizon=" + std::to_string(want.horizon) +
                                   ", policy.n_action_steps=" + std::to_string(want.n_action_steps) +
                                   "]; DiffTOP's horizon is policy.model.horizon) or mark it `ablation: true`");
  }
}

// The in-training evaluations of every entry on this task: no more episodes than its validation range
// holds, and no seed in its demonstration or test range (ValidationSeeds).
void SuitePlanner::CheckValidationEval(const TaskConfig& task, const std::string& what) const {
  for (std::size_t k = 0; k < suite_.policies.size(); ++k) {
    const ValidationEvalConfig v = ValidationEvalOf(k);
    if (!v.enabled()) continue;
    try {
      ValidationSeeds(task, v, v.where);
    } catch (const ConfigError& e) {
      throw ConfigError(e.where(), what + " (" + task.name + "), policies[" + std::to_string(k) + "] (" +
                                       suite_.policies[k].name + ").validation_eval: " + e.message());
    }
  }
}

// A reference entry (noop, expert: apps/reference_policies.h) is neither trained nor configured: no
// config, base or steps.
void SuitePlanner::CheckReferenceEntry(std::size_t i) const {
  const SuitePolicyConfig& p = suite_.policies[i];
  const std::string what = "policies[" + std::to_string(i) + "] (" + p.name + ")";
  auto refuse = [&](const std::string& key) {
    throw ConfigError(p.where, what + ": the reference policy '" + p.policy + "' is not trained and takes no `" +
                                   key + "`; remove it");
  };
  if (!p.config.empty()) refuse("config");
  if (!p.base.empty()) refuse("base");
  if (p.steps) refuse("steps");
  if (!p.set.empty()) refuse("set");
  if (p.validation_eval) refuse("validation_eval");
  CheckNoRepeats(p.observations, p.where, what + ".observations");
}

// Every comparison names two entries of the suite, different ones.
void SuitePlanner::CheckComparisons() const {
  for (std::size_t i = 0; i < suite_.comparisons.size(); ++i) {
    const SuiteComparison& c = suite_.comparisons[i];
    const std::string what = "comparisons[" + std::to_string(i) + "]";
    for (const std::string* e : {&c.a, &c.b}) {
      if (!policy_index_.count(*e)) {
        throw ConfigError(c.where, what + ": '" + *e + "' names no policy entry of the suite (entries: " +
                                       EntryNames() + ")");
      }
    }
    if (c.a == c.b) throw ConfigError(c.where, what + ": compares '" + c.a + "' with itself");
  }
}

// Entry i's base names an entry, and following the bases never comes back to an entry on the chain.
void SuitePlanner::CheckBase(std::size_t i) const {
  const SuitePolicyConfig& p = suite_.policies[i];
  if (p.base.empty()) return;
  const std::string what = "policies[" + std::to_string(i) + "] (" + p.name + ")";
  if (!policy_index_.count(p.base)) {
    throw ConfigError(p.where, what + ": base '" + p.base +
                                   "' names no policy entry of the suite (entries: " + EntryNames() + ")");
  }
  if (IsReferenceKind(suite_.policies[policy_index_.at(p.base)].policy)) {
    throw ConfigError(p.where, what + ": base '" + p.base + "' is a reference row (" +
                                   suite_.policies[policy_index_.at(p.base)].policy +
                                   "), which has no checkpoint to build on");
  }
  std::vector<std::string> chain = {p.name};
  std::string next = p.base;
  while (!next.empty()) {
    if (Contains(chain, next)) {
      chain.push_back(next);
      throw ConfigError(p.where, what + ": the bases form a cycle: " + Join(chain, " -> "));
    }
    chain.push_back(next);
    const auto it = policy_index_.find(next);
    next = it == policy_index_.end() ? "" : suite_.policies[it->second].base;
  }
}

// Task i: its config file (a registered name or a path), loaded completely; then the suite's defaults
// filled in (modes, demonstrations, evaluation seeds) and checked against the task.
ResolvedTask SuitePlanner::ResolveTask(std::size_t i) {
  SuiteTaskConfig& t = suite_.tasks[i];
  const std::string what = "tasks[" + std::to_string(i) + "]";
  if (t.set) {
    throw ConfigError(t.where, what + ".set: a task's own overrides are a key of RL suites (with an `rl:` "
                                      "section); in an imitation suite put task.* overrides in the suite's `set`");
  }
  std::string path;
  if (NamesYamlFile(t.task)) {
    path = ResolveSuiteRelative(t.task, suite_dir_, t.where, what + ".task");
  } else {
    try {
      path = ResolveTaskPath(t.task);
    } catch (const InputError& e) {
      throw ConfigError(t.where, what + ".task: " + e.message());
    }
  }
  TaskConfig task;
  try {
    task = LoadTaskConfig(path, suite_.set);
  } catch (const InputError& e) {
    // A --set override that does not fit is the flag's error (the suite file is fine).
    if (e.where().file.starts_with("--set ")) {
      throw ConfigError(e.where(), what + " (" + t.task + "): " + e.message());
    }
    throw ConfigError(t.where, what + ".task: task '" + t.task + "' does not load: " + e.what());
  }
  if (!task_index_.emplace(task.name, i).second) {
    throw ConfigError(t.where, what + ": task '" + task.name + "' is listed twice (also tasks[" +
                                   std::to_string(task_index_[task.name]) + "])");
  }
  if (NamesYamlFile(t.task)) t.task = path;
  if (t.observations.empty()) t.observations = suite_.observations;
  CheckTaskModesAndSteps(t, task, what);
  if (!t.demos) t.demos = suite_.demos.value_or(task.demos.episodes);
  const SplitConfig& split = SplitOf(task, suite_.eval_split);
  if (!t.eval_episodes) t.eval_episodes = suite_.eval_episodes.value_or(split.episodes);
  if (!t.eval_seed_start) t.eval_seed_start = suite_.eval_seed_start.value_or(split.seed_start);
  CheckSeedSplits(t, task, what);
  CheckValidationEval(task, what);
  CheckBasesRunWhereDependentsDo(t, task);
  plan_.tasks.push_back(task);
  return {task, path, ToYaml(task)};
}

void SuitePlanner::CheckTaskModesAndSteps(const SuiteTaskConfig& t, const TaskConfig& task,
                                          const std::string& what) const {
  std::set<std::string> modes;
  for (const std::string& m : t.observations) {
    if (!modes.insert(m).second) throw ConfigError(t.where, what + ".observations lists '" + m + "' twice");
    if (!Contains(task.observations, m)) {
      throw ConfigError(t.where, what + ": task '" + task.name + "' does not offer observation mode '" + m +
                                     "' (it offers: " + Join(task.observations) + ")");
    }
  }
  for (const auto& [entry, n] : t.steps) {
    if (!policy_index_.count(entry)) {
      throw ConfigError(t.where, what + ".steps: '" + entry +
                                     "' names no policy entry of the suite (entries: " + EntryNames() + ")");
    }
    if (IsReferenceKind(suite_.policies[policy_index_.at(entry)].policy)) {
      throw ConfigError(t.where, what + ".steps: '" + entry + "' is a reference row, which is not trained");
    }
  }
}

// The protocol's seed ranges (docs/protocol.md): the suite's demonstrations must stay out of the task's
// validation and test ranges, and the cells' evaluation seeds must stay out of the demonstrations and of
// the split they are not evaluated on (a test suite never reports validation seeds, a validation suite
// never looks at test seeds).
void SuitePlanner::CheckSeedSplits(const SuiteTaskConfig& t, const TaskConfig& task,
                                   const std::string& what) const {
  struct Range {
    std::string name;
    int64_t lo, hi;
  };
  auto text = [](const Range& r) { return r.name + " [" + std::to_string(r.lo) + ", " + std::to_string(r.hi) + ")"; };
  const Range demos{"the demonstration seeds (" + std::to_string(*t.demos) + " demos)", task.demos.seed_start,
                    task.demos.seed_start + *t.demos};
  const Range validation{"the task's validation seeds", task.validation.seed_start, task.validation.end()};
  const Range test{"the task's test seeds (its `eval` split)", task.eval.seed_start, task.eval.end()};
  const bool on_test = suite_.eval_split == EvalSplit::kTest;
  const Range evaluated{std::string("the evaluation seeds (eval_split: ") + EnumName(suite_.eval_split) + ")",
                        *t.eval_seed_start, *t.eval_seed_start + *t.eval_episodes};
  const std::pair<const Range*, const Range*> pairs[] = {
      {&demos, &validation}, {&demos, &test}, {&evaluated, &demos}, {&evaluated, on_test ? &validation : &test}};
  for (const auto& [a, b] : pairs) {
    if (a->lo < b->hi && b->lo < a->hi) {
      throw ConfigError(t.where, what + " (" + task.name + "): " + text(*a) + " overlap " + text(*b) +
                                     (a == &evaluated ? ": change eval_seed_start / eval_episodes or eval_split"
                                                      : ": use fewer demos or move the task's seed ranges"));
    }
  }
}

void SuitePlanner::CheckBasesRunWhereDependentsDo(const SuiteTaskConfig& t, const TaskConfig& task) const {
  for (std::size_t k = 0; k < suite_.policies.size(); ++k) {
    const SuitePolicyConfig& p = suite_.policies[k];
    if (p.base.empty()) continue;
    const SuitePolicyConfig& b = suite_.policies[policy_index_.at(p.base)];
    for (const std::string& m : t.observations) {
      if (RunsOn(p, task.name, m) && !RunsOn(b, task.name, m)) {
        throw ConfigError(p.where, "policies[" + std::to_string(k) + "] (" + p.name + ") runs on " +
                                       task.name + " with observation mode " + m + " but its base '" +
                                       b.name + "' does not (its tasks: " +
                                       (b.tasks.empty() ? std::string("all") : Join(b.tasks)) +
                                       "; its observations: " +
                                       (b.observations.empty() ? std::string("all") : Join(b.observations)) + ")");
      }
    }
  }
}

// The demonstration set of (task, mode) and its cells: every entry that runs on the mode, every seed.
void SuitePlanner::ExpandTaskMode(const SuiteTaskConfig& t, const ResolvedTask& task,
                                  const std::string& mode) {
  const std::string& name = task.config.name;
  DemosSpec d;
  d.id = name + "/" + mode;
  d.task_path = task.path;
  d.task = name;
  d.obs = mode;
  d.episodes = *t.demos;
  d.set = OverridesOf(suite_.set, "task");
  const std::string demos_key =
      Fingerprint(task.yaml + "\nobs: " + mode + "\nepisodes: " + std::to_string(d.episodes));
  d.file = "demos/" + name + "-" + mode + "-n" + std::to_string(d.episodes) + "-" + demos_key + ".h5";
  const int64_t seed_start = task.config.demos.seed_start;
  d.cache_key = Fingerprint("difftop demos cache v" + std::to_string(kDemoCacheVersion) + ", format v" +
                            std::to_string(kDemoFormatVersion) + "\nseeds: [" + std::to_string(seed_start) +
                            ", " + std::to_string(seed_start + d.episodes) + ")\nobs: " + mode +
                            "\nepisodes: " + std::to_string(d.episodes) + "\ntask:\n" + task.yaml);
  plan_.demos.push_back(d);

  std::map<std::string, std::string> fingerprints;  // "<entry>/<seed>" -> fingerprint, for the bases
  for (std::size_t k = 0; k < suite_.policies.size(); ++k) {
    const SuitePolicyConfig& p = suite_.policies[k];
    if (!RunsOn(p, name, mode)) continue;
    // A reference row is not trained: one cell per (task, mode), under the first training seed.
    const bool reference = IsReferenceKind(p.policy);
    for (uint64_t seed : suite_.seeds) {
      if (reference && seed != suite_.seeds.front()) break;
      CellSpec c;
      c.id = name + "/" + mode + "/" + p.name + "/seed" + std::to_string(seed);
      c.task_path = task.path;
      c.task = name;
      c.obs = mode;
      c.policy = p.name;
      c.policy_kind = p.policy;
      c.policy_config = p.config;
      c.set = p.set;  // the entry's policy overrides first: the suite's (and --set) win
      c.set.insert(c.set.end(), suite_.set.begin(), suite_.set.end());
      c.steps = StepsOf(t, k);
      c.train_seed = seed;
      c.base = p.base;
      if (!p.base.empty()) c.base_cell = name + "/" + mode + "/" + p.base + "/seed" + std::to_string(seed);
      if (!reference) {
        c.demos = d.id;
        c.demos_file = d.file;
        c.demos_episodes = d.episodes;
      }
      c.eval_split = suite_.eval_split;
      c.eval_seed_start = *t.eval_seed_start;
      c.eval_episodes = *t.eval_episodes;
      c.validation_seed_start = task.config.validation.seed_start;
      c.validation_episodes = task.config.validation.episodes;
      c.validation_eval = ValidationEvalOf(k);
      c.stop_after_success_steps = suite_.stop_after_success_steps;
      c.videos = std::min(suite_.videos, *t.eval_episodes);
      c.fingerprint = CellFingerprint(t, task, mode, d, k, seed, &fingerprints);
      plan_.cells.push_back(std::move(c));
    }
  }
}

// Hashes every input that determines the results of entry k's cell (apps/suite.h: CellSpec::fingerprint),
// its base cell's fingerprint included. `memo` holds those of this (task, mode) computed so far.
std::string SuitePlanner::CellFingerprint(const SuiteTaskConfig& t, const ResolvedTask& task,
                                          const std::string& mode, const DemosSpec& demos, std::size_t k,
                                          uint64_t seed, std::map<std::string, std::string>* memo) const {
  const SuitePolicyConfig& p = suite_.policies[k];
  const std::string key = p.name + "/" + std::to_string(seed);
  if (const auto it = memo->find(key); it != memo->end()) return it->second;
  const std::optional<int64_t> steps = StepsOf(t, k);
  std::string text =
      "task:\n" + task.yaml + "\nobs: " + mode + "\nkind: " + p.policy + "\nconfig:\n" + config_texts_[k] +
      "\nsteps: " + (steps ? std::to_string(*steps) : "default") + "\nseed: " + std::to_string(seed) +
      "\ndemos: " + (IsReferenceKind(p.policy) ? std::string("none") : demos.file) +
      "\neval: " + std::to_string(*t.eval_seed_start) + " " +
      std::to_string(*t.eval_episodes) + " " + std::to_string(suite_.stop_after_success_steps) +
      "\ncheckpoint: " + EnumName(suite_.checkpoint);
  // The task.* overrides are in the task's YAML; the policy.* ones change the config (absent: no text, so
  // the fingerprints of runs without overrides stay what they were).
  for (const std::string& o : PolicyOverrides(k)) text += "\nset: " + o;
  // The in-training evaluation changes train_log.jsonl, not the weights (absent when off, likewise).
  if (const ValidationEvalConfig v = ValidationEvalOf(k); v.enabled()) {
    text += "\nvalidation_eval: " + std::to_string(v.every_steps) + " " + std::to_string(v.episodes);
  }
  if (suite_.eval_split != EvalSplit::kTest) text += "\neval_split: " + std::string(EnumName(suite_.eval_split));
  if (!p.base.empty()) {
    text += "\nbase: " + CellFingerprint(t, task, mode, demos, policy_index_.at(p.base), seed, memo);
  }
  return (*memo)[key] = Fingerprint(text);
}

// train.steps of entry k on task t: the task's per-entry override, else the entry's.
std::optional<int64_t> SuitePlanner::StepsOf(const SuiteTaskConfig& t, std::size_t k) const {
  const auto it = t.steps.find(suite_.policies[k].name);
  return it != t.steps.end() ? std::optional<int64_t>(it->second) : suite_.policies[k].steps;
}

std::string SuitePlanner::EntryNames() const {
  std::vector<std::string> names;
  for (const SuitePolicyConfig& q : suite_.policies) names.push_back(q.name);
  return Join(names);
}


// ---- RL suites (a suite with an `rl:` section): cells are `difftop rl` runs (apps/rl_cell.h).

// Validates an RL suite and expands it (PlanSuite). The steps, in order: the suite's name and seeds, the
// imitation-only keys it must not use, its overrides; every agent entry (name, kind from RlAgentKinds(),
// RL config); then task by task: the task config (with its own and the suite's task.* overrides), its
// modes, steps and test seeds, and for every entry on every mode the resolved RL config (the entry's,
// the task's, then the suite's rl.* overrides), its validation episodes and the report steps; then the
// cells. Every step throws a ConfigError located in the suite file (or at a --set flag).
class RlSuitePlanner {
 public:
  explicit RlSuitePlanner(const SuiteConfig& suite);
  SuitePlan Plan();

 private:
  void RefuseImitationKeys() const;
  void CheckReportSteps() const;
  void ResolveAgent(std::size_t k);
  std::string ResolveTaskPath(std::size_t i);
  void CheckTaskModesAndSteps(std::size_t i, const TaskConfig& task) const;
  std::vector<std::string> CellOverrides(std::size_t i, std::size_t k) const;
  RlConfig LoadCellRlConfig(std::size_t i, std::size_t k, const TaskConfig& task) const;
  void CheckCellConfig(std::size_t i, std::size_t k, const TaskConfig& task, const RlConfig& config,
                       int64_t steps) const;
  void ExpandTask(std::size_t i, const std::string& path, const TaskConfig& task);
  std::string What(std::size_t i, std::size_t k) const;

  SuitePlan plan_;
  SuiteConfig& suite_;
  std::string file_;
  std::string suite_dir_;
  std::map<std::string, std::size_t> agent_index_;
  std::map<std::string, std::size_t> task_index_;
};

RlSuitePlanner::RlSuitePlanner(const SuiteConfig& suite)
    : plan_{suite, {}, {}, {}},
      suite_(plan_.suite),
      file_(suite.source_file.empty() ? "<suite>" : suite.source_file),
      suite_dir_(suite.source_file.empty() ? "." : DirName(suite.source_file)) {}

SuitePlan RlSuitePlanner::Plan() {
  CheckSuiteNameAndSeeds(suite_, file_);
  RefuseImitationKeys();
  CheckReportSteps();
  CheckOverrides(suite_.set, {"task", "rl"});
  for (std::size_t k = 0; k < suite_.policies.size(); ++k) ResolveAgent(k);
  for (std::size_t i = 0; i < suite_.tasks.size(); ++i) {
    const std::string path = ResolveTaskPath(i);
    SuiteTaskConfig& t = suite_.tasks[i];
    TaskConfig task;
    std::vector<std::string> task_sets = t.set.value_or(std::vector<std::string>{});
    try {
      CheckOverrides(task_sets, {"task", "rl"});
    } catch (const InputError& e) {
      throw ConfigError(t.where, "tasks[" + std::to_string(i) + "].set: " + e.message());
    }
    task_sets.insert(task_sets.end(), suite_.set.begin(), suite_.set.end());
    try {
      task = LoadTaskConfig(path, task_sets);
    } catch (const InputError& e) {
      if (e.where().file.starts_with("--set ")) {
        throw ConfigError(e.where(), "tasks[" + std::to_string(i) + "] (" + t.task + "): " + e.message());
      }
      throw ConfigError(t.where, "tasks[" + std::to_string(i) + "].task: task '" + t.task +
                                     "' does not load: " + e.what());
    }
    if (!task_index_.emplace(task.name, i).second) {
      throw ConfigError(t.where, "tasks[" + std::to_string(i) + "]: task '" + task.name +
                                     "' is listed twice (also tasks[" + std::to_string(task_index_[task.name]) + "])");
    }
    CheckTaskModesAndSteps(i, task);
    plan_.tasks.push_back(task);
    ExpandTask(i, path, task);
  }
  CheckEntryTaskFilters(suite_, task_index_);
  return std::move(plan_);
}

// The keys of imitation suites that mean nothing for online RL: refused rather than ignored.
void RlSuitePlanner::RefuseImitationKeys() const {
  const SourceLocation top{file_, 1, 1};
  auto refuse = [](const SourceLocation& where, const std::string& key, const std::string& why) {
    throw ConfigError(where, key + ": not a key of an RL suite (it has an `rl:` section): " + why + "; remove it");
  };
  if (suite_.demos) refuse(top, "demos", "RL cells record no demonstrations");
  if (!suite_.comparisons.empty()) refuse(top, "comparisons", "paired differences are an imitation-table section");
  if (suite_.validation_eval.enabled()) {
    refuse(top, "validation_eval", "the RL loop evaluates on validation seeds every loop.eval_every steps of its config");
  }
  if (suite_.same_control) refuse(top, "same_control", "RL agents plan every action_repeat steps");
  if (suite_.eval_split != EvalSplit::kTest) {
    refuse(top, "eval_split", "an RL cell's final evaluation is on test seeds (the loop's own are validation seeds)");
  }
  if (suite_.eval_seed_start) refuse(top, "eval_seed_start", "the final evaluation uses the first test seeds");
  if (suite_.stop_after_success_steps != 0) refuse(top, "stop_after_success_steps", "RL episodes run to their end");
  for (std::size_t k = 0; k < suite_.policies.size(); ++k) {
    const SuitePolicyConfig& p = suite_.policies[k];
    const std::string what = "policies[" + std::to_string(k) + "] (" + p.name + ").";
    if (!p.base.empty()) refuse(p.where, what + "base", "an RL agent trains from scratch");
    if (p.validation_eval) refuse(p.where, what + "validation_eval", "set rl.loop.eval_every in the entry's `set`");
    if (p.ablation) refuse(p.where, what + "ablation", "it belongs to same_control");
  }
  for (std::size_t i = 0; i < suite_.tasks.size(); ++i) {
    const SuiteTaskConfig& t = suite_.tasks[i];
    const std::string what = "tasks[" + std::to_string(i) + "] (" + t.task + ").";
    if (t.demos) refuse(t.where, what + "demos", "RL cells record no demonstrations");
    if (t.eval_seed_start) refuse(t.where, what + "eval_seed_start", "the final evaluation uses the first test seeds");
  }
}

void RlSuitePlanner::CheckReportSteps() const {
  const std::vector<int64_t>& steps = suite_.rl->report_steps;
  for (std::size_t j = 1; j < steps.size(); ++j) {
    if (steps[j] <= steps[j - 1]) {
      throw ConfigError(suite_.rl->where, "rl.report_steps must be ascending without repeats (" +
                                              std::to_string(steps[j - 1]) + " then " + std::to_string(steps[j]) + ")");
    }
  }
}

// Entry k: a safe, unique name; an agent of RlAgentKinds() (default: the name); its RL config (default:
// rl/configs/<kind>.yaml); its `set` of rl.* overrides only.
void RlSuitePlanner::ResolveAgent(std::size_t k) {
  SuitePolicyConfig& p = suite_.policies[k];
  const std::string what = "policies[" + std::to_string(k) + "]";
  if (!IsSafeName(p.name)) {
    throw ConfigError(p.where, what + ".name '" + p.name +
                                   "' must use only letters, digits and _ . + - (it names columns and directories)");
  }
  if (!agent_index_.emplace(p.name, k).second) {
    throw ConfigError(p.where, what + ".name: agent entry '" + p.name + "' is listed twice (also policies[" +
                                   std::to_string(agent_index_[p.name]) + "])");
  }
  if (p.policy.empty()) p.policy = p.name;
  if (!Contains(RlAgentKinds(), p.policy)) {
    throw ConfigError(p.where, what + " (" + p.name + "): unknown RL agent '" + p.policy +
                                   "' (agents: " + Join(RlAgentKinds()) +
                                   "; set `policy:` to one of them when `name` is a column label)");
  }
  if (p.config.empty()) {
    p.config = RepoRoot() + "/rl/configs/" + p.policy + ".yaml";
    if (!FileExists(p.config)) {
      throw ConfigError(p.where, what + " (" + p.name + "): agent '" + p.policy + "' has no default config at " +
                                     p.config + "; set `config:`");
    }
  } else {
    p.config = ResolveSuiteRelative(p.config, suite_dir_, p.where, what + ".config");
  }
  for (const std::string& o : p.set) {
    if (!o.starts_with("rl.")) {
      throw ConfigError(p.where, what + " (" + p.name + ").set: '" + o +
                                     "' is not an RL-config override (an agent entry's `set` takes "
                                     "rl.<path>=<value>; task overrides go in the task's or the suite's `set`)");
    }
  }
  for (const std::string& m : p.observations) {
    if (m != "state" && m != "rgb") {
      throw ConfigError(p.where, what + " (" + p.name + ").observations: '" + m +
                                     "' is not an RL observation mode (state or rgb: the replay buffer stores no "
                                     "point clouds)");
    }
  }
  CheckNoRepeats(p.observations, p.where, what + ".observations");
}

std::string RlSuitePlanner::ResolveTaskPath(std::size_t i) {
  SuiteTaskConfig& t = suite_.tasks[i];
  const std::string what = "tasks[" + std::to_string(i) + "]";
  if (NamesYamlFile(t.task)) {
    t.task = ResolveSuiteRelative(t.task, suite_dir_, t.where, what + ".task");
    return t.task;
  }
  try {
    return difftop::ResolveTaskPath(t.task);
  } catch (const InputError& e) {
    throw ConfigError(t.where, what + ".task: " + e.message());
  }
}

// The task's modes (state or rgb, offered by the task), its per-entry steps (naming entries) and its
// final evaluation's episodes (default 10, at most the task's test seeds).
void RlSuitePlanner::CheckTaskModesAndSteps(std::size_t i, const TaskConfig& task) const {
  SuiteTaskConfig& t = suite_.tasks[i];
  const std::string what = "tasks[" + std::to_string(i) + "] (" + task.name + ")";
  if (t.observations.empty()) t.observations = suite_.observations;
  CheckNoRepeats(t.observations, t.where, what + ".observations");
  for (const std::string& m : t.observations) {
    if (m != "state" && m != "rgb") {
      throw ConfigError(t.where, what + ": observation mode '" + m +
                                     "' is not an RL mode (state or rgb: the replay buffer stores no point clouds)");
    }
    if (!Contains(task.observations, m)) {
      throw ConfigError(t.where, what + ": task '" + task.name + "' does not offer observation mode '" + m +
                                     "' (it offers: " + Join(task.observations) + ")");
    }
  }
  for (const auto& [entry, n] : t.steps) {
    if (!agent_index_.count(entry)) {
      std::vector<std::string> names;
      for (const SuitePolicyConfig& q : suite_.policies) names.push_back(q.name);
      throw ConfigError(t.where, what + ".steps: '" + entry + "' names no agent entry of the suite (entries: " +
                                     Join(names) + ")");
    }
  }
  if (!t.eval_episodes) t.eval_episodes = suite_.eval_episodes.value_or(std::min<int>(10, task.eval.episodes));
  if (*t.eval_episodes > task.eval.episodes) {
    throw ConfigError(t.where, what + ": eval_episodes " + std::to_string(*t.eval_episodes) +
                                   " is more than the task's " + std::to_string(task.eval.episodes) +
                                   " test seeds (its `eval` split; the final evaluation uses the first ones)");
  }
}

// The overrides of cell (task i, entry k): the entry's, the task's, then the suite's (and --set), which win.
std::vector<std::string> RlSuitePlanner::CellOverrides(std::size_t i, std::size_t k) const {
  std::vector<std::string> all = suite_.policies[k].set;
  const std::vector<std::string> task_sets = suite_.tasks[i].set.value_or(std::vector<std::string>{});
  all.insert(all.end(), task_sets.begin(), task_sets.end());
  all.insert(all.end(), suite_.set.begin(), suite_.set.end());
  return all;
}

std::string RlSuitePlanner::What(std::size_t i, std::size_t k) const {
  return "tasks[" + std::to_string(i) + "] (" + suite_.tasks[i].task + "), policies[" + std::to_string(k) + "] (" +
         suite_.policies[k].name + ")";
}

// The RL config of cell (task i, entry k), loaded completely (before any work starts).
RlConfig RlSuitePlanner::LoadCellRlConfig(std::size_t i, std::size_t k, const TaskConfig& task) const {
  RlConfig config;
  try {
    config = LoadYamlFileWithOverrides<RlConfig>(suite_.policies[k].config, "rl", CellOverrides(i, k), "rl");
  } catch (const InputError& e) {
    throw ConfigError(e.where().file.starts_with("--set ") ? e.where() : suite_.policies[k].where,
                      What(i, k) + " on " + task.name + ": the RL config does not load: " + e.what());
  }
  // As `difftop rl` completes it (rl_config.h CompleteRlConfig): the fingerprint is the run's config.
  if (!CompleteRlConfig(suite_.policies[k].policy, &config)) {
    throw ConfigError(suite_.policies[k].where,
                      What(i, k) + ": its RL config (with the overrides) has a `difftop` section, which only the "
                                   "difftop_rl agent uses: remove it or its rl.difftop.* overrides for this entry");
  }
  return config;
}

// The loop's validation evaluations fit the task's validation seeds, and every report step the cell
// reaches falls on one of its evaluations (a multiple of loop.eval_every).
void RlSuitePlanner::CheckCellConfig(std::size_t i, std::size_t k, const TaskConfig& task, const RlConfig& config,
                                     int64_t steps) const {
  const SuitePolicyConfig& p = suite_.policies[k];
  if (config.loop.eval_episodes > task.validation.episodes) {
    throw ConfigError(p.where, What(i, k) + ": loop.eval_episodes " + std::to_string(config.loop.eval_episodes) +
                                   " is more than the " + std::to_string(task.validation.episodes) +
                                   " validation seeds of task '" + task.name + "' (set rl.loop.eval_episodes)");
  }
  for (const int64_t s : suite_.rl->report_steps) {
    if (s > steps) continue;
    if (config.loop.eval_every <= 0 || s % config.loop.eval_every != 0) {
      throw ConfigError(suite_.rl->where,
                        "rl.report_steps: " + std::to_string(s) + " is not a multiple of loop.eval_every (" +
                            std::to_string(config.loop.eval_every) + ") of " + What(i, k) +
                            ", so no validation evaluation falls on it; change the step or rl.loop.eval_every");
    }
  }
}

// The cells of task i: every mode, every entry that runs on it, every seed.
void RlSuitePlanner::ExpandTask(std::size_t i, const std::string& path, const TaskConfig& task) {
  const SuiteTaskConfig& t = suite_.tasks[i];
  const std::string task_yaml = ToYaml(task);
  for (const std::string& mode : t.observations) {
    for (std::size_t k = 0; k < suite_.policies.size(); ++k) {
      const SuitePolicyConfig& p = suite_.policies[k];
      if (!RunsOn(p, task.name, mode)) continue;
      const auto it = t.steps.find(p.name);
      const std::optional<int64_t> steps = it != t.steps.end() ? std::optional<int64_t>(it->second) : p.steps;
      if (!steps) {
        throw ConfigError(p.where, What(i, k) + ": no environment steps: give the entry `steps: N` (or the task "
                                                "`steps: {" + p.name + ": N}`)");
      }
      const RlConfig config = LoadCellRlConfig(i, k, task);
      CheckCellConfig(i, k, task, config, *steps);
      for (const uint64_t seed : suite_.seeds) {
        CellSpec c;
        c.id = task.name + "/" + mode + "/" + p.name + "/seed" + std::to_string(seed);
        c.task_path = path;
        c.task = task.name;
        c.obs = mode;
        c.policy = p.name;
        c.policy_kind = p.policy;
        c.policy_config = p.config;
        c.set = CellOverrides(i, k);
        c.steps = steps;
        c.train_seed = seed;
        c.eval_split = EvalSplit::kTest;
        c.eval_seed_start = task.eval.seed_start;
        c.eval_episodes = *t.eval_episodes;
        c.validation_seed_start = task.validation.seed_start;
        c.validation_episodes = task.validation.episodes;
        c.videos = 0;
        c.rl = true;
        c.fingerprint = Fingerprint("rl cell\ntask:\n" + task_yaml + "\nobs: " + mode + "\nagent: " + p.policy +
                                    "\nconfig:\n" + ToYaml(config) + "\nsteps: " + std::to_string(*steps) +
                                    "\nseed: " + std::to_string(seed) + "\nfinal_eval: test " +
                                    std::to_string(c.eval_seed_start) + " " + std::to_string(c.eval_episodes));
        plan_.cells.push_back(std::move(c));
      }
    }
  }
}
}  // namespace

std::string Fingerprint(const std::string& text) {
  uint64_t h = 14695981039346656037ull;
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return Hex64(h);
}

std::vector<std::string> ShippedSuiteNames() {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(fs::path(RepoRoot()) / "tasks" / "suites", ec)) {
    if (entry.path().extension() == ".yaml") names.push_back(entry.path().stem().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

std::string ResolveSuitePath(const std::string& name_or_path) {
  if (NamesYamlFile(name_or_path)) return name_or_path;
  const std::string path = RepoRoot() + "/tasks/suites/" + name_or_path + ".yaml";
  if (!FileExists(path)) {
    throw ConfigError({"--suite"}, "unknown suite '" + name_or_path +
                                       "' (shipped: " + Join(ShippedSuiteNames()) +
                                       "; or give the path of a suite YAML file)");
  }
  return path;
}

SuiteConfig LoadSuiteConfig(const std::string& name_or_path) {
  const std::string path = ResolveSuitePath(name_or_path);
  SuiteConfig s = LoadYamlFile<SuiteConfig>(path, "suite");
  s.source_file = path;
  return s;
}

SuiteConfig LoadSuiteConfigFromString(const std::string& yaml, const std::string& file) {
  SuiteConfig s = LoadYamlString<SuiteConfig>(yaml, file, "suite");
  s.source_file = file;
  return s;
}

SuitePlan PlanSuite(const SuiteConfig& suite) {
  CheckValid(suite, "PlanSuite");
  if (suite.is_rl()) return RlSuitePlanner(suite).Plan();
  return SuitePlanner(suite).Plan();
}

}  // namespace difftop
