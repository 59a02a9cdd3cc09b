#pragma once
/// THE policy registry: one explicit list of every policy, built in apps/policies.cc (one line per
/// policy, no static self-registration) and passed to whatever makes, trains or loads a policy by
/// name: the commands, the benchmark runner, evaluation, and dependent policies loading their base.
///
///   const PolicyRegistry& registry = Policies();                  // apps/policies.h
///   TrainedPolicy t = registry.Train("bc", request);              // trains, writes request.out_dir
///   std::unique_ptr<LearnedPolicy> p = registry.Load("runs/bc");  // reads the checkpoint's policy_kind
///   BasePolicy base = registry.LoadBase("runs/bc");               // entries that can serve as a base
///
/// A registry line is Entry<P>({...}) for a LearnedPolicy class P (learning/learned_policy.h): the
/// generic LoadLearnedPolicy<P> and TrainLearnedPolicy<P> below give every policy the same `load` and
/// `train`, so adding a policy is its class, its YAML and that one line (docs/adding_a_policy.md). The
/// registry contract test (tests/apps/policies_test.cc) checks every entry: save, load, act identically.
///
/// Training by request (`difftop train`, the runner): the config is the request's YAML or the entry's
/// default, with the request's `policy.` overrides (--set) applied to the YAML and --steps / --seed to
/// the loaded config; a base (--base) is copied into <out>/base/ and loaded from
/// there through this registry; the demonstrations must be of the request's task; the checkpoint
/// directory gets config.yaml (RunConfigYaml), task.yaml, train_log.jsonl and checkpoint.h5.

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/dataset.h"
#include "core/errors.h"
#include "core/yaml_io.h"
#include "core/yaml_merge.h"
#include "learning/learned_policy.h"

namespace difftop {

/// Everything `difftop train` passes a policy's train function.
struct TrainRequest {
  /// The policy's YAML; empty: the registry entry's default config.
  std::string config_path;
  std::string obs_mode;
  std::string demos_path;
  std::string out_dir;
  /// The resolved task config, stored with the checkpoint (evaluation rebuilds the env from it).
  std::string task_name;
  std::string task_config_yaml;
  /// Command-line overrides of train.steps and train.seed. Overriding steps also rescales a cosine
  /// schedule's total_steps to the new count.
  std::optional<int64_t> steps;
  std::optional<uint64_t> seed;
  /// The command's `--set <scope>.<path>=<value>` values (core/yaml_merge.h), in order: the `policy.`
  /// ones change the policy's YAML before it is checked; all are listed under `set` in config.yaml
  /// (the `task.` ones were applied to task_config_yaml by the caller).
  std::vector<std::string> overrides;
  /// Checkpoint directory of a trained base policy (learning/base_policy.h); empty: none. A policy
  /// that needs one rejects an empty base_dir; one whose config can take a base (IBC's seed_from_base)
  /// is set up to use it; one that takes none rejects a non-empty one.
  std::string base_dir;
  bool progress = true;
  /// In-training evaluation (learning/trainer.h): every validation_eval.every_steps steps and at the
  /// last one, `evaluate` rolls out the policy being trained (holding its inference weights) and its
  /// result is a line of train_log.jsonl; recorded under `validation_eval` in config.yaml. The caller
  /// (apps/evaluate.h: ValidationEvaluator) chooses the seeds: the first validation_eval.episodes of the
  /// task's validation range. Required when validation_eval.every_steps > 0.
  ValidationEvalConfig validation_eval;
  std::function<InTrainingEval(Policy* policy, int64_t step)> evaluate;
};

/// Applies the request's steps / seed overrides to a TrainConfig (see TrainRequest).
void ApplyTrainOverrides(const TrainRequest& request, TrainConfig* train);

/// The resolved run config for <dir>/config.yaml: policy, obs, task, demos, the --set values (`set`, when
/// there are any), `validation_eval` (when on) and the policy's resolved config (YAML text) under `config`.
std::string RunConfigYaml(const std::string& policy_kind, const TrainRequest& request,
                          const std::string& policy_config_yaml);

struct TrainedPolicy {
  std::unique_ptr<LearnedPolicy> policy;
  TrainSummary summary;
};

class PolicyRegistry;

/// The receding-horizon control of a policy (learning/policy.h: ChunkedPolicy): actions per predicted
/// chunk and actions executed before predicting again. A policy that predicts one action per step
/// (BC-RNN, IBC's default) has {1, 1}; one with horizon > 1 is "chunked" (docs/protocol.md rule 5).
struct ChunkControl {
  int horizon = 1;
  int n_action_steps = 1;
  bool chunked() const { return horizon > 1; }
  bool operator==(const ChunkControl&) const = default;
};

struct PolicyEntry {
  std::string name;     // Policy::kind()
  std::string summary;  // one line for --help
  /// The default config, relative to the repository root (e.g. "baselines/configs/bc.yaml").
  std::string default_config;
  /// Whether it can serve as a frozen base of another policy (PolicyRegistry::LoadBase).
  bool can_be_base = false;
  /// An untrained policy (initialized weights, identity normalizers) from the YAML at `config_path`
  /// (empty: the default config) for the observation mode, dims and action_dim in `metadata`; a
  /// dependent gets an untrained default base (PolicyRegistry::MakeDefaultBase).
  std::function<std::unique_ptr<LearnedPolicy>(const PolicyRegistry&, const std::string& config_path,
                                               const PolicyMetadata& metadata)>
      make;
  /// Trains on request.demos_path and writes request.out_dir (learning/policy_checkpoint.h layout).
  std::function<TrainedPolicy(const PolicyRegistry&, const TrainRequest& request)> train;
  /// Loads <dir>/checkpoint.h5 written by this policy (and its base from <dir>/base/).
  std::function<std::unique_ptr<LearnedPolicy>(const PolicyRegistry&, const std::string& dir)> load;
  /// The resolved config (YAML text) of the YAML at `config_path` (empty: the default config) with the
  /// `policy.` overrides of `overrides` applied: what training would use before --steps / --seed.
  std::function<std::string(const PolicyRegistry&, const std::string& config_path,
                            const std::vector<std::string>& overrides)>
      resolve_config;
  /// The control of the YAML at `config_path` (empty: the default config) with the `policy.` overrides
  /// applied; nullopt when it is the base's (Residual takes its base's horizon and n_action_steps).
  std::function<std::optional<ChunkControl>(const PolicyRegistry&, const std::string& config_path,
                                            const std::vector<std::string>& overrides)>
      control;
};

class PolicyRegistry {
 public:
  /// Appends an entry; std::invalid_argument for a name already registered.
  void Add(PolicyEntry entry);

  /// Every entry, in registration order.
  const std::vector<PolicyEntry>& entries() const { return entries_; }
  /// nullptr when `name` is not registered.
  const PolicyEntry* Find(const std::string& name) const;
  /// The entry of `name`; ConfigError naming `where` (e.g. "--policy") and listing the names otherwise.
  const PolicyEntry& Get(const std::string& name, const std::string& where = "--policy") const;
  std::vector<std::string> names() const;
  /// The names of the entries that can serve as a base.
  std::vector<std::string> base_names() const;
  /// <root>/<entry.default_config>
  std::string DefaultConfigPath(const std::string& name) const;
  /// PolicyEntry::resolve_config of `kind` (`difftop config --policy`).
  std::string ResolvedConfigYaml(const std::string& kind, const std::string& config_path,
                                 const std::vector<std::string>& overrides) const;

  std::unique_ptr<LearnedPolicy> Make(const std::string& kind, const std::string& config_path,
                                      const PolicyMetadata& metadata) const;
  TrainedPolicy Train(const std::string& kind, const TrainRequest& request) const;
  /// Reads the checkpoint's policy_kind and loads it with that entry (DataError for a missing
  /// checkpoint or an unregistered kind).
  std::unique_ptr<LearnedPolicy> Load(const std::string& dir) const;
  /// Load, for a frozen base: DataError if the checkpoint's kind cannot serve as one (listing those that
  /// can). The result remembers `dir`.
  BasePolicy LoadBase(const std::string& dir) const;
  /// An untrained policy of the first kind that can serve as a base, with its default config.
  BasePolicy MakeDefaultBase(const PolicyMetadata& metadata) const;

 private:
  std::vector<PolicyEntry> entries_;
};

// ---- The generic load and train every registry entry uses (see learning/learned_policy.h). ----

namespace registry_internal {

/// "a, b, c"
std::string JoinNames(const std::vector<std::string>& names);

template <class P>
bool UsesBase(const typename P::Config& config) {
  if constexpr (requires { P::UsesBase(config); }) {
    return P::UsesBase(config);
  } else {
    return false;
  }
}

/// Why `base` cannot serve `config` ("" if it can).
template <class P>
std::string BaseMismatch(const typename P::Config& config, const ChunkedPolicy& base) {
  if constexpr (requires { P::BaseMismatch(config, base); }) {
    return P::BaseMismatch(config, base);
  } else {
    return "";
  }
}

/// The control a config states: model.horizon (DiffTOP) or horizon, with n_action_steps; none of them:
/// its base's when it trains on one, else one action per step.
template <class P>
std::optional<ChunkControl> ControlOf(const typename P::Config& c) {
  if constexpr (requires { c.model.horizon; c.n_action_steps; }) {
    return ChunkControl{c.model.horizon, c.n_action_steps};
  } else if constexpr (requires { c.horizon; c.n_action_steps; }) {
    return ChunkControl{c.horizon, c.n_action_steps};
  } else if (UsesBase<P>(c)) {
    return std::nullopt;
  } else {
    return ChunkControl{};
  }
}

/// Decides whether the request's policy trains on a base: --base on a config that takes none is
/// adopted where the policy allows it (P::AdoptBase) and rejected otherwise; a config that needs one
/// without --base is rejected. Errors name --base.
template <class P>
void ResolveBaseUse(const PolicyRegistry& registry, const TrainRequest& request, const std::string& config_path,
                    typename P::Config* config) {
  const std::string kind = P::kKind;
  if (!request.base_dir.empty() && !UsesBase<P>(*config)) {
    std::string why = kind + " trains from demonstrations alone and takes no base policy";
    if constexpr (requires { P::AdoptBase(config); }) why = P::AdoptBase(config);
    if (!why.empty()) throw ConfigError({"--base", 0, 0}, why);
  }
  if (request.base_dir.empty() && UsesBase<P>(*config)) {
    throw ConfigError({"--base", 0, 0}, kind + " needs --base <checkpoint dir> of a trained base policy (" +
                                            JoinNames(registry.base_names()) + ") with the config " + config_path +
                                            " (train one first, e.g. difftop train --policy bc ...)");
  }
}

/// Copies the request's base into <out>/base/, loads it through the registry and checks that it was
/// trained for the request's task and observation mode, on demonstrations of `data`'s sizes.
BasePolicy StageAndLoadBase(const PolicyRegistry& registry, const TrainRequest& request);
void CheckBaseFitsData(const BasePolicy& base, const TrainRequest& request, const DemoDataset& data);
/// ConfigError at --demos unless the demonstrations are of the request's task.
void CheckDemosTask(const DemoDataset& data, const TrainRequest& request);
/// The policy's metadata for training on `data`; with a base, its demonstration seeds are added
/// (evaluation must avoid both).
PolicyMetadata TrainingMetadata(const std::string& kind, const TrainRequest& request, const DemoDataset& data,
                                const BasePolicy& base);
/// Creates request.out_dir and writes task.yaml there (nothing for an empty out_dir); the options of
/// the training loop ("train <kind>", the resolved run config).
TrainOptions PrepareOutput(const std::string& kind, const TrainRequest& request, const std::string& config_yaml);

}  // namespace registry_internal

/// A policy of class P from its checkpoint directory: metadata of kind P::kKind, its stored config, its
/// base from <dir>/base/ when the config uses one, then every parameter group and the normalizers.
template <class P>
std::unique_ptr<P> LoadLearnedPolicy(const PolicyRegistry& registry, const std::string& dir) {
  const CheckpointReader reader(CheckpointPath(dir));
  const PolicyMetadata metadata = ReadPolicyMetadataOfKind(reader, P::kKind);
  const typename P::Config config = ReadPolicyConfig<typename P::Config>(reader, metadata);
  BasePolicy base;
  if (registry_internal::UsesBase<P>(config)) base = registry.LoadBase(dir + "/base");
  auto policy = std::make_unique<P>(config, metadata, std::move(base));
  policy->ReadCheckpoint(reader);
  return policy;
}

/// `difftop train --policy <P::kKind>` (see the file comment).
template <class P>
TrainedPolicy TrainLearnedPolicy(const PolicyRegistry& registry, const TrainRequest& request) {
  using Config = typename P::Config;
  namespace ri = registry_internal;
  const std::string path = request.config_path.empty() ? registry.DefaultConfigPath(P::kKind) : request.config_path;
  Config config = LoadYamlFileWithOverrides<Config>(path, P::kKind, request.overrides, "policy");
  ApplyTrainOverrides(request, &config.train);
  ri::ResolveBaseUse<P>(registry, request, path, &config);
  BasePolicy base;
  if (ri::UsesBase<P>(config)) {
    base = ri::StageAndLoadBase(registry, request);
    if (const std::string why = ri::BaseMismatch<P>(config, *base.policy); !why.empty()) {
      throw ConfigError({"--base", 0, 0}, request.base_dir + ": " + why);
    }
  }
  const DemoDataset data(request.demos_path, P::DatasetOptions(config, request.obs_mode, base.policy.get()));
  ri::CheckDemosTask(data, request);
  if (base) ri::CheckBaseFitsData(base, request, data);
  PolicyMetadata metadata = ri::TrainingMetadata(P::kKind, request, data, base);
  TrainedPolicy trained;
  auto policy = std::make_unique<P>(config, std::move(metadata), std::move(base));
  TrainOptions options = ri::PrepareOutput(P::kKind, request, policy->metadata().policy_config_yaml);
  if (request.validation_eval.enabled()) {
    options.evaluate_every = request.validation_eval.every_steps;
    options.evaluate = [&request, p = policy.get()](int64_t step) { return request.evaluate(p, step); };
  }
  trained.summary = policy->Train(data, options);
  trained.policy = std::move(policy);
  return trained;
}

/// One registry line: Entry<BcPolicy>({.summary = "...", .default_config = "baselines/configs/bc.yaml",
/// .can_be_base = true}).
struct EntryInfo {
  std::string summary;
  std::string default_config;
  bool can_be_base = false;
};
template <class P>
PolicyEntry Entry(EntryInfo info) {
  PolicyEntry e;
  e.name = P::kKind;
  e.summary = std::move(info.summary);
  e.default_config = std::move(info.default_config);
  e.can_be_base = info.can_be_base;
  e.make = [](const PolicyRegistry& registry, const std::string& config_path,
              const PolicyMetadata& metadata) -> std::unique_ptr<LearnedPolicy> {
    const std::string path = config_path.empty() ? registry.DefaultConfigPath(P::kKind) : config_path;
    const typename P::Config config = LoadYamlFile<typename P::Config>(path, P::kKind);
    BasePolicy base;
    if (registry_internal::UsesBase<P>(config)) base = registry.MakeDefaultBase(metadata);
    return std::make_unique<P>(config, metadata, std::move(base));
  };
  e.train = [](const PolicyRegistry& registry, const TrainRequest& request) {
    return TrainLearnedPolicy<P>(registry, request);
  };
  e.load = [](const PolicyRegistry& registry, const std::string& dir) -> std::unique_ptr<LearnedPolicy> {
    return LoadLearnedPolicy<P>(registry, dir);
  };
  e.resolve_config = [](const PolicyRegistry& registry, const std::string& config_path,
                        const std::vector<std::string>& overrides) {
    const std::string path = config_path.empty() ? registry.DefaultConfigPath(P::kKind) : config_path;
    return ToYaml(LoadYamlFileWithOverrides<typename P::Config>(path, P::kKind, overrides, "policy"));
  };
  e.control = [](const PolicyRegistry& registry, const std::string& config_path,
                 const std::vector<std::string>& overrides) {
    const std::string path = config_path.empty() ? registry.DefaultConfigPath(P::kKind) : config_path;
    return registry_internal::ControlOf<P>(
        LoadYamlFileWithOverrides<typename P::Config>(path, P::kKind, overrides, "policy"));
  };
  return e;
}

}  // namespace difftop
