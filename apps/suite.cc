#include "apps/suite.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <set>

#include "apps/policies.h"
#include "learning/trainer.h"
#include "core/paths.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

namespace fs = std::filesystem;

std::string Join(const std::vector<std::string>& v, const std::string& sep = ", ") {
  std::string s;
  for (const std::string& x : v) s += (s.empty() ? "" : sep) + x;
  return s;
}

bool Contains(const std::vector<std::string>& v, const std::string& x) {
  return std::find(v.begin(), v.end(), x) != v.end();
}

bool LooksLikePath(const std::string& s) {
  return s.find('/') != std::string::npos || s.ends_with(".yaml") || s.ends_with(".yml");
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
  if (LooksLikePath(name_or_path)) return name_or_path;
  const std::string path = RepoRoot() + "/tasks/suites/" + name_or_path + ".yaml";
  if (!FileExists(path)) {
    throw ConfigError({"--suite", 0, 0}, "unknown suite '" + name_or_path +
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

SuitePlan PlanSuite(const SuiteConfig& input) {
  SuitePlan plan;
  plan.suite = input;
  SuiteConfig& suite = plan.suite;
  const std::string file = suite.source_file.empty() ? "<suite>" : suite.source_file;
  const std::string suite_dir = suite.source_file.empty() ? "." : DirName(suite.source_file);
  const SourceLocation top{file, 1, 1};
  if (!IsSafeName(suite.name)) {
    throw ConfigError(top, "suite name '" + suite.name +
                               "' must use only letters, digits and _ . + - (it names the output directory)");
  }
  {
    std::set<uint64_t> seen;
    for (uint64_t s : suite.seeds) {
      if (!seen.insert(s).second) {
        throw ConfigError(top, "seeds lists training seed " + std::to_string(s) + " twice");
      }
    }
  }

  // Policies: names, kinds, configs, bases, cycles.
  std::map<std::string, std::size_t> policy_index;
  for (std::size_t i = 0; i < suite.policies.size(); ++i) {
    SuitePolicyConfig& p = suite.policies[i];
    const std::string what = "policies[" + std::to_string(i) + "]";
    if (!IsSafeName(p.name)) {
      throw ConfigError(p.where,
                        what + ".name '" + p.name +
                            "' must use only letters, digits and _ . + - (it names columns and directories)");
    }
    if (!policy_index.emplace(p.name, i).second) {
      throw ConfigError(p.where, what + ".name: policy entry '" + p.name +
                                     "' is listed twice (also policies[" +
                                     std::to_string(policy_index[p.name]) + "])");
    }
    if (p.policy.empty()) p.policy = p.name;
    if (Policies().Find(p.policy) == nullptr) {
      throw ConfigError(p.where, what + " (" + p.name + "): unknown policy '" + p.policy +
                                     "' (registered: " + Join(Policies().names()) +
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
      p.config = ResolveSuiteRelative(p.config, suite_dir, p.where, what + ".config");
    }
    std::set<std::string> modes;
    for (const std::string& m : p.observations) {
      if (!modes.insert(m).second) throw ConfigError(p.where, what + ".observations lists '" + m + "' twice");
    }
  }
  for (std::size_t i = 0; i < suite.policies.size(); ++i) {
    const SuitePolicyConfig& p = suite.policies[i];
    if (p.base.empty()) continue;
    const std::string what = "policies[" + std::to_string(i) + "] (" + p.name + ")";
    if (!policy_index.count(p.base)) {
      std::vector<std::string> names;
      for (const SuitePolicyConfig& q : suite.policies) names.push_back(q.name);
      throw ConfigError(p.where, what + ": base '" + p.base +
                                     "' names no policy entry of the suite (entries: " + Join(names) + ")");
    }
    // Follow the chain of bases; coming back to an entry on the chain is a cycle.
    std::vector<std::string> chain = {p.name};
    std::string next = p.base;
    while (!next.empty()) {
      if (Contains(chain, next)) {
        chain.push_back(next);
        throw ConfigError(p.where, what + ": the bases form a cycle: " + Join(chain, " -> "));
      }
      chain.push_back(next);
      const auto it = policy_index.find(next);
      next = it == policy_index.end() ? "" : suite.policies[it->second].base;
    }
  }
  auto runs_on = [](const SuitePolicyConfig& p, const std::string& mode) {
    return p.observations.empty() || Contains(p.observations, mode);
  };

  // Policy config texts (part of every cell's fingerprint).
  std::vector<std::string> config_texts;
  for (const SuitePolicyConfig& p : suite.policies) config_texts.push_back(ReadFile(p.config));

  // Tasks: resolve and load every config; modes, demonstrations, evaluation seeds.
  std::map<std::string, std::size_t> task_index;
  for (std::size_t i = 0; i < suite.tasks.size(); ++i) {
    SuiteTaskConfig& t = suite.tasks[i];
    const std::string what = "tasks[" + std::to_string(i) + "]";
    std::string path;
    if (LooksLikePath(t.task)) {
      path = ResolveSuiteRelative(t.task, suite_dir, t.where, what + ".task");
    } else {
      try {
        path = ResolveTaskPath(t.task);
      } catch (const InputError& e) {
        throw ConfigError(t.where, what + ".task: " + e.message());
      }
    }
    TaskConfig task;
    try {
      task = LoadTaskConfig(path);
    } catch (const InputError& e) {
      throw ConfigError(t.where, what + ".task: task '" + t.task + "' does not load: " + e.what());
    }
    if (!task_index.emplace(task.name, i).second) {
      throw ConfigError(t.where, what + ": task '" + task.name + "' is listed twice (also tasks[" +
                                     std::to_string(task_index[task.name]) + "])");
    }
    if (LooksLikePath(t.task)) t.task = path;
    if (t.observations.empty()) t.observations = suite.observations;
    std::set<std::string> modes;
    for (const std::string& m : t.observations) {
      if (!modes.insert(m).second) throw ConfigError(t.where, what + ".observations lists '" + m + "' twice");
      if (!Contains(task.observations, m)) {
        throw ConfigError(t.where, what + ": task '" + task.name + "' does not offer observation mode '" + m +
                                       "' (it offers: " + Join(task.observations) + ")");
      }
    }
    for (const auto& [entry, n] : t.steps) {
      if (!policy_index.count(entry)) {
        std::vector<std::string> names;
        for (const SuitePolicyConfig& q : suite.policies) names.push_back(q.name);
        throw ConfigError(t.where, what + ".steps: '" + entry +
                                       "' names no policy entry of the suite (entries: " + Join(names) + ")");
      }
    }
    auto steps_of = [&](std::size_t k) -> std::optional<int64_t> {
      const auto it = t.steps.find(suite.policies[k].name);
      return it != t.steps.end() ? std::optional<int64_t>(it->second) : suite.policies[k].steps;
    };
    if (!t.demos) t.demos = suite.demos.value_or(task.demos.episodes);
    if (!t.eval_episodes) t.eval_episodes = suite.eval_episodes.value_or(task.eval.episodes);
    if (!t.eval_seed_start) t.eval_seed_start = suite.eval_seed_start.value_or(task.eval.seed_start);
    const int64_t d0 = task.demos.seed_start, d1 = d0 + *t.demos;
    const int64_t e0 = *t.eval_seed_start, e1 = e0 + *t.eval_episodes;
    const int64_t s0 = task.eval.seed_start, s1 = s0 + task.eval.episodes;
    if (d0 < e1 && e0 < d1) {
      throw ConfigError(t.where, what + " (" + task.name + "): demonstration seeds [" + std::to_string(d0) +
                                     ", " + std::to_string(d1) + ") overlap the evaluation seeds [" +
                                     std::to_string(e0) + ", " + std::to_string(e1) +
                                     "): use fewer demos or another eval_seed_start");
    }
    if (d0 < s1 && s0 < d1) {
      throw ConfigError(t.where, what + " (" + task.name + "): " + std::to_string(*t.demos) +
                                     " demonstrations (seeds from " + std::to_string(d0) +
                                     ") would reach the task's evaluation split from " + std::to_string(s0));
    }
    for (std::size_t k = 0; k < suite.policies.size(); ++k) {
      const SuitePolicyConfig& p = suite.policies[k];
      if (p.base.empty()) continue;
      const SuitePolicyConfig& b = suite.policies[policy_index.at(p.base)];
      for (const std::string& m : t.observations) {
        if (runs_on(p, m) && !runs_on(b, m)) {
          throw ConfigError(p.where, "policies[" + std::to_string(k) + "] (" + p.name + ") runs on " +
                                         task.name + " with observation mode " + m + " but its base '" +
                                         b.name + "' does not (its observations: " + Join(b.observations) +
                                         ")");
        }
      }
    }
    plan.tasks.push_back(task);

    const std::string task_yaml = ToYaml(task);
    for (const std::string& m : t.observations) {
      DemosSpec d;
      d.id = task.name + "/" + m;
      d.task_path = path;
      d.task = task.name;
      d.obs = m;
      d.episodes = *t.demos;
      const std::string demos_key =
          Fingerprint(task_yaml + "\nobs: " + m + "\nepisodes: " + std::to_string(d.episodes));
      d.file = "demos/" + task.name + "-" + m + "-n" + std::to_string(d.episodes) + "-" + demos_key + ".h5";
      plan.demos.push_back(d);

      // Cells of this (task, mode); fingerprints need the base's, so they are computed on demand.
      std::map<std::string, std::string> fingerprints;  // "<entry>/<seed>" -> fingerprint
      std::function<std::string(std::size_t, uint64_t)> fingerprint = [&](std::size_t k, uint64_t seed) {
        const SuitePolicyConfig& p = suite.policies[k];
        const std::string key = p.name + "/" + std::to_string(seed);
        if (const auto it = fingerprints.find(key); it != fingerprints.end()) return it->second;
        std::string text =
            "task:\n" + task_yaml + "\nobs: " + m + "\nkind: " + p.policy + "\nconfig:\n" + config_texts[k] +
            "\nsteps: " + (steps_of(k) ? std::to_string(*steps_of(k)) : "default") +
            "\nseed: " + std::to_string(seed) + "\ndemos: " + d.file +
            "\neval: " + std::to_string(*t.eval_seed_start) + " " + std::to_string(*t.eval_episodes) + " " +
            std::to_string(suite.stop_after_success_steps) + "\ncheckpoint: " + suite.checkpoint;
        if (!p.base.empty()) text += "\nbase: " + fingerprint(policy_index.at(p.base), seed);
        return fingerprints[key] = Fingerprint(text);
      };
      for (std::size_t k = 0; k < suite.policies.size(); ++k) {
        const SuitePolicyConfig& p = suite.policies[k];
        if (!runs_on(p, m)) continue;
        for (uint64_t seed : suite.seeds) {
          CellSpec c;
          c.id = task.name + "/" + m + "/" + p.name + "/seed" + std::to_string(seed);
          c.task_path = path;
          c.task = task.name;
          c.obs = m;
          c.policy = p.name;
          c.policy_kind = p.policy;
          c.policy_config = p.config;
          c.steps = steps_of(k);
          c.train_seed = seed;
          c.base = p.base;
          if (!p.base.empty())
            c.base_cell = task.name + "/" + m + "/" + p.base + "/seed" + std::to_string(seed);
          c.demos = d.id;
          c.demos_file = d.file;
          c.demos_episodes = d.episodes;
          c.eval_seed_start = *t.eval_seed_start;
          c.eval_episodes = *t.eval_episodes;
          c.stop_after_success_steps = suite.stop_after_success_steps;
          c.videos = std::min(suite.videos, *t.eval_episodes);
          c.fingerprint = fingerprint(k, seed);
          plan.cells.push_back(std::move(c));
        }
      }
    }
  }
  return plan;
}

}  // namespace difftop
