#include "learning/registry.h"

#include <algorithm>

#include "core/atomic_file.h"
#include "core/paths.h"

namespace difftop {
namespace {

std::string Join(const std::vector<std::string>& v) {
  std::string s;
  for (const std::string& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

}  // namespace

void ApplyTrainOverrides(const TrainRequest& request, TrainConfig* train) {
  if (request.seed) train->seed = *request.seed;
  if (request.steps) {
    if (*request.steps < 1) throw ConfigError({"--steps", 0, 0}, "--steps must be positive");
    train->steps = *request.steps;
    nn::LrScheduleConfig& s = train->optimizer.schedule;
    if (s.kind == nn::LrScheduleKind::kCosine) {
      s.total_steps = train->steps;
      s.warmup_steps = std::min(s.warmup_steps, train->steps - 1);
    }
  }
}

std::string RunConfigYaml(const std::string& policy_kind, const TrainRequest& request,
                          const std::string& policy_config_yaml) {
  YAML::Node node(YAML::NodeType::Map);
  node["policy"] = policy_kind;
  node["obs"] = request.obs_mode;
  node["task"] = request.task_name;
  node["demos"] = request.demos_path;
  if (!request.overrides.empty()) {
    YAML::Node set(YAML::NodeType::Sequence);
    for (const std::string& o : request.overrides) set.push_back(o);
    node["set"] = set;
  }
  if (request.validation_eval.enabled()) {
    node["validation_eval"]["every_steps"] = request.validation_eval.every_steps;
    node["validation_eval"]["episodes"] = request.validation_eval.episodes;
  }
  node["config"] = YAML::Load(policy_config_yaml);
  return "# difftop train: the resolved run config (the task's is in task.yaml)\n" + EmitYaml(node) + "\n";
}

void PolicyRegistry::Add(PolicyEntry entry) {
  if (Find(entry.name) != nullptr) {
    throw std::invalid_argument("PolicyRegistry: '" + entry.name + "' is registered twice");
  }
  entries_.push_back(std::move(entry));
}

const PolicyEntry* PolicyRegistry::Find(const std::string& name) const {
  for (const PolicyEntry& e : entries_) {
    if (e.name == name) return &e;
  }
  return nullptr;
}

const PolicyEntry& PolicyRegistry::Get(const std::string& name, const std::string& where) const {
  const PolicyEntry* e = Find(name);
  if (e == nullptr) {
    throw ConfigError({where, 0, 0}, "unknown policy '" + name + "' (registered: " + Join(names()) + ")");
  }
  return *e;
}

std::vector<std::string> PolicyRegistry::names() const {
  std::vector<std::string> out;
  for (const PolicyEntry& e : entries_) out.push_back(e.name);
  return out;
}

std::vector<std::string> PolicyRegistry::base_names() const {
  std::vector<std::string> out;
  for (const PolicyEntry& e : entries_) {
    if (e.can_be_base) out.push_back(e.name);
  }
  return out;
}

std::string PolicyRegistry::DefaultConfigPath(const std::string& name) const {
  return RepoRoot() + "/" + Get(name).default_config;
}

std::string PolicyRegistry::ResolvedConfigYaml(const std::string& kind, const std::string& config_path,
                                               const std::vector<std::string>& overrides) const {
  return Get(kind).resolve_config(*this, config_path, overrides);
}

std::unique_ptr<LearnedPolicy> PolicyRegistry::Make(const std::string& kind, const std::string& config_path,
                                                    const PolicyMetadata& metadata) const {
  return Get(kind).make(*this, config_path, metadata);
}

TrainedPolicy PolicyRegistry::Train(const std::string& kind, const TrainRequest& request) const {
  return Get(kind).train(*this, request);
}

namespace {

// The entry of the checkpoint in `dir` (DataError for a missing checkpoint or an unregistered kind).
const PolicyEntry& EntryOfCheckpoint(const PolicyRegistry& registry, const std::string& dir) {
  const std::string path = CheckpointPath(dir);
  const std::string kind = CheckpointReader(path).GetMetadata("policy_kind");
  const PolicyEntry* e = registry.Find(kind);
  if (e == nullptr) {
    throw DataError({path, 0, 0}, "/metadata/policy_kind: '" + kind + "' is not a registered policy (registered: " +
                                      Join(registry.names()) + "); written by another version of difftop?");
  }
  return *e;
}

}  // namespace

std::unique_ptr<LearnedPolicy> PolicyRegistry::Load(const std::string& dir) const {
  return EntryOfCheckpoint(*this, dir).load(*this, dir);
}

BasePolicy PolicyRegistry::LoadBase(const std::string& dir) const {
  const PolicyEntry& e = EntryOfCheckpoint(*this, dir);
  if (!e.can_be_base) {
    throw DataError({CheckpointPath(dir), 0, 0}, "/metadata/policy_kind: a '" + e.name +
                                                     "' policy cannot serve as a base policy (base policies: " +
                                                     Join(base_names()) + ")");
  }
  BasePolicy base;
  base.policy = e.load(*this, dir);
  base.dir = dir;
  return base;
}

BasePolicy PolicyRegistry::MakeDefaultBase(const PolicyMetadata& metadata) const {
  for (const PolicyEntry& e : entries_) {
    if (!e.can_be_base) continue;
    PolicyMetadata m = metadata;
    m.policy_kind = e.name;
    BasePolicy base;
    base.policy = e.make(*this, "", m);
    return base;
  }
  throw std::logic_error("PolicyRegistry: no registered policy can serve as a base");
}

namespace registry_internal {

std::string JoinNames(const std::vector<std::string>& names) { return Join(names); }

BasePolicy StageAndLoadBase(const PolicyRegistry& registry, const TrainRequest& request) {
  const PolicyMetadata meta = ReadPolicyMetadata(CheckpointReader(CheckpointPath(request.base_dir)));
  if (meta.observation_mode != request.obs_mode) {
    throw ConfigError({"--base", 0, 0}, request.base_dir + " holds a policy for observation mode '" +
                                            meta.observation_mode + "', not '" + request.obs_mode + "'");
  }
  if (!request.task_name.empty() && meta.task_name != request.task_name) {
    throw ConfigError({"--base", 0, 0}, request.base_dir + " holds a policy for task '" + meta.task_name +
                                            "', not '" + request.task_name + "'");
  }
  return registry.LoadBase(StageBaseDir(request.base_dir, request.out_dir));
}

void CheckBaseFitsData(const BasePolicy& base, const TrainRequest& request, const DemoDataset& data) {
  const auto* learned = dynamic_cast<const LearnedPolicy*>(base.policy.get());
  const bool dims_fit = learned == nullptr || learned->metadata().obs_dims == data.dims();
  if (!dims_fit || base.policy->action_dim() != data.action_dim()) {
    throw ConfigError({"--base", 0, 0}, request.base_dir +
                                            " holds a policy for other observation sizes or action_dim than " +
                                            request.demos_path + " (" + std::to_string(base.policy->action_dim()) +
                                            " vs " + std::to_string(data.action_dim()) + " actions)");
  }
}

void CheckDemosTask(const DemoDataset& data, const TrainRequest& request) {
  if (!request.task_name.empty() && data.task() != request.task_name) {
    throw ConfigError({"--demos", 0, 0}, request.demos_path + " holds demonstrations of task '" + data.task() +
                                             "', not '" + request.task_name + "'");
  }
}

PolicyMetadata TrainingMetadata(const std::string& kind, const TrainRequest& request, const DemoDataset& data,
                                const BasePolicy& base) {
  // The config YAML is set by the policy's constructor (from the config it resolves).
  PolicyMetadata m = MakePolicyMetadata(kind, "", request.obs_mode, data, request.task_name, request.task_config_yaml);
  if (const auto* learned = dynamic_cast<const LearnedPolicy*>(base.policy.get())) {
    const std::vector<uint64_t> own = m.train_seeds;
    for (uint64_t s : learned->metadata().train_seeds) {
      if (std::find(own.begin(), own.end(), s) == own.end()) m.train_seeds.push_back(s);
    }
  }
  return m;
}

TrainOptions PrepareOutput(const std::string& kind, const TrainRequest& request, const std::string& config_yaml) {
  if (request.validation_eval.enabled() && !request.evaluate) {
    throw std::invalid_argument("TrainRequest: validation_eval.every_steps > 0 needs an evaluate callback");
  }
  TrainOptions options;
  options.label = "train " + kind;
  options.out_dir = request.out_dir;
  options.progress = request.progress;
  options.resolved_config_yaml = RunConfigYaml(kind, request, config_yaml);
  if (!request.out_dir.empty()) {
    MakeDirs(request.out_dir);
    options.files["task.yaml"] = request.task_config_yaml;  // written with the first checkpoint
  }
  return options;
}

}  // namespace registry_internal

}  // namespace difftop
