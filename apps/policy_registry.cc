#include "apps/policy_registry.h"

#include "baselines/bc.h"
#include "baselines/diffusion.h"
#include "baselines/ibc.h"
#include "core/errors.h"
#include "core/yaml_io.h"

namespace difftop {
namespace {

std::string Join(const std::vector<std::string>& v) {
  std::string s;
  for (const std::string& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

PolicyEntry BcEntry() {
  PolicyEntry e;
  e.name = "bc";
  e.summary = "behaviour cloning: encoder + MLP head -> action chunk, MSE (baselines/bc.h)";
  e.make = [](const std::string& config_path, const PolicyMetadata& metadata) -> std::unique_ptr<Policy> {
    const std::string path = config_path.empty() ? DefaultPolicyConfigPath("bc") : config_path;
    return std::make_unique<BcPolicy>(LoadYamlFile<BcConfig>(path, "bc"), metadata);
  };
  e.train = [](const TrainRequest& request) {
    TrainedPolicy t;
    t.policy = TrainBc(request, &t.summary);
    return t;
  };
  e.load = [](const std::string& dir) -> std::unique_ptr<Policy> { return BcPolicy::Load(dir); };
  return e;
}

PolicyEntry DiffusionEntry() {
  PolicyEntry e;
  e.name = "diffusion";
  e.summary =
      "Diffusion Policy: DDPM over an action chunk, DDIM sampling, EMA weights (baselines/diffusion.h)";
  e.make = [](const std::string& config_path, const PolicyMetadata& metadata) -> std::unique_ptr<Policy> {
    const std::string path = config_path.empty() ? DefaultPolicyConfigPath("diffusion") : config_path;
    return std::make_unique<DiffusionPolicy>(LoadYamlFile<DiffusionConfig>(path, "diffusion"), metadata);
  };
  e.train = [](const TrainRequest& request) {
    TrainedPolicy t;
    t.policy = TrainDiffusion(request, &t.summary);
    return t;
  };
  e.load = [](const std::string& dir) -> std::unique_ptr<Policy> { return DiffusionPolicy::Load(dir); };
  return e;
}

PolicyEntry IbcEntry() {
  PolicyEntry e;
  e.name = "ibc";
  e.summary =
      "Implicit BC: energy network, InfoNCE, DFO or Langevin inference, optional base seeding "
      "(baselines/ibc.h)";
  e.make = [](const std::string& config_path, const PolicyMetadata& metadata) -> std::unique_ptr<Policy> {
    const std::string path = config_path.empty() ? DefaultPolicyConfigPath("ibc") : config_path;
    return std::make_unique<IbcPolicy>(LoadYamlFile<IbcConfig>(path, "ibc"), metadata);
  };
  e.train = [](const TrainRequest& request) {
    TrainedPolicy t;
    t.policy = TrainIbc(request, &t.summary);
    return t;
  };
  e.load = [](const std::string& dir) -> std::unique_ptr<Policy> { return IbcPolicy::Load(dir); };
  return e;
}

}  // namespace

const std::vector<PolicyEntry>& PolicyRegistry() {
  static const std::vector<PolicyEntry> registry = {
      BcEntry(),
      DiffusionEntry(),
      IbcEntry(),
  };
  return registry;
}

const PolicyEntry* FindPolicy(const std::string& name) {
  for (const PolicyEntry& e : PolicyRegistry()) {
    if (e.name == name) return &e;
  }
  return nullptr;
}

std::vector<std::string> RegisteredPolicyNames() {
  std::vector<std::string> names;
  for (const PolicyEntry& e : PolicyRegistry()) names.push_back(e.name);
  return names;
}

const PolicyEntry& PolicyEntryOrThrow(const std::string& kind, const std::string& where) {
  const PolicyEntry* e = FindPolicy(kind);
  if (e == nullptr) {
    throw ConfigError({where, 0, 0},
                      "unknown policy '" + kind + "' (registered: " + Join(RegisteredPolicyNames()) + ")");
  }
  return *e;
}

std::unique_ptr<Policy> MakePolicy(const std::string& kind, const std::string& config_path,
                                   const PolicyMetadata& metadata) {
  return PolicyEntryOrThrow(kind).make(config_path, metadata);
}

TrainedPolicy TrainPolicy(const std::string& kind, const TrainRequest& request) {
  return PolicyEntryOrThrow(kind).train(request);
}

std::unique_ptr<Policy> LoadPolicy(const std::string& dir) {
  const std::string path = CheckpointPath(dir);
  const std::string kind = CheckpointReader(path).GetMetadata("policy_kind");
  const PolicyEntry* e = FindPolicy(kind);
  if (e == nullptr) {
    throw DataError({path, 0, 0},
                    "/metadata/policy_kind: '" + kind + "' is not a registered policy (registered: " +
                        Join(RegisteredPolicyNames()) + "); written by another version of difftop?");
  }
  return e->load(dir);
}

}  // namespace difftop
