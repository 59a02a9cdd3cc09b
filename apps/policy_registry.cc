#include "apps/policy_registry.h"

#include "baselines/bc.h"
#include "baselines/bc_rnn.h"
#include "baselines/diffusion.h"
#include "baselines/ibc.h"
#include "baselines/residual.h"
#include "core/errors.h"
#include "core/yaml_io.h"
#include "policy/difftop_policy.h"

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

PolicyEntry DiffTopEntry() {
  PolicyEntry e;
  e.name = "difftop";
  e.summary = "DiffTOP: differentiable trajectory optimization over a learned latent model (policy/difftop_policy.h)";
  e.make = [](const std::string& config_path, const PolicyMetadata& metadata) -> std::unique_ptr<Policy> {
    const std::string path = config_path.empty() ? DiffTopConfigPath() : config_path;
    const DiffTopConfig config = LoadYamlFile<DiffTopConfig>(path, "difftop");
    std::unique_ptr<ChunkedPolicy> base;
    if (config.init == "base") {
      // An untrained DiffTOP gets an untrained default BC as its base.
      PolicyMetadata m = metadata;
      m.policy_kind = "bc";
      base = std::make_unique<BcPolicy>(LoadYamlFile<BcConfig>(DefaultPolicyConfigPath("bc"), "bc"), m);
    }
    return std::make_unique<DiffTopPolicy>(config, metadata, std::move(base));
  };
  e.train = [](const TrainRequest& request) {
    TrainedPolicy t;
    t.policy = TrainDiffTop(request, &t.summary);
    return t;
  };
  e.load = [](const std::string& dir) -> std::unique_ptr<Policy> { return DiffTopPolicy::Load(dir); };
  return e;
}

PolicyEntry BcRnnEntry() {
  PolicyEntry e;
  e.name = "bc_rnn";
  e.summary =
      "BC-RNN (robomimic): per-frame encoder + GRU over seq_len steps -> action, MSE or GMM "
      "(baselines/bc_rnn.h)";
  e.make = [](const std::string& config_path, const PolicyMetadata& metadata) -> std::unique_ptr<Policy> {
    const std::string path = config_path.empty() ? DefaultPolicyConfigPath("bc_rnn") : config_path;
    return std::make_unique<BcRnnPolicy>(LoadYamlFile<BcRnnConfig>(path, "bc_rnn"), metadata);
  };
  e.train = [](const TrainRequest& request) {
    TrainedPolicy t;
    t.policy = TrainBcRnn(request, &t.summary);
    return t;
  };
  e.load = [](const std::string& dir) -> std::unique_ptr<Policy> { return BcRnnPolicy::Load(dir); };
  return e;
}

PolicyEntry ResidualEntry() {
  PolicyEntry e;
  e.name = "residual";
  e.summary =
      "residual: frozen base (--base: bc, bc_rnn, diffusion) + zero-initialized MLP delta, clip(base + scale "
      "delta) (baselines/residual.h)";
  // Untrained, the residual needs some base: an untrained bc from its default config (training takes the
  // base from --base).
  e.make = [](const std::string& config_path, const PolicyMetadata& metadata) -> std::unique_ptr<Policy> {
    const std::string path = config_path.empty() ? DefaultPolicyConfigPath("residual") : config_path;
    auto base =
        std::make_unique<BcPolicy>(LoadYamlFile<BcConfig>(DefaultPolicyConfigPath("bc"), "bc"), metadata);
    return std::make_unique<ResidualPolicy>(LoadYamlFile<ResidualConfig>(path, "residual"), metadata,
                                            std::move(base));
  };
  e.train = [](const TrainRequest& request) {
    TrainedPolicy t;
    t.policy = TrainResidual(request, &t.summary);
    return t;
  };
  e.load = [](const std::string& dir) -> std::unique_ptr<Policy> { return ResidualPolicy::Load(dir); };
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
      BcRnnEntry(),
      ResidualEntry(),
      DiffusionEntry(),
      IbcEntry(),
      DiffTopEntry(),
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
