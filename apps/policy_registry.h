#pragma once
/// The explicit policy registry (no static self-registration): one line per policy in PolicyRegistry()
/// (apps/policy_registry.cc). The commands and the benchmark runner only go through it and the Policy
/// interface, never a policy's own header.
///
///   TrainedPolicy t = TrainPolicy("bc", request);        // trains, writes request.out_dir
///   std::unique_ptr<Policy> p = LoadPolicy("runs/bc");   // reads the checkpoint's policy_kind
///
/// Adding a policy: implement it (a Policy, usually a ChunkedPolicy + TrainableModel, baselines/trainer.h),
/// ship baselines/configs/<name>.yaml, and add one Entry line to PolicyRegistry(); the registry contract
/// test (tests/apps/policy_registry_test.cc) then checks that it saves, loads and acts identically.

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "baselines/policy_checkpoint.h"
#include "baselines/trainer.h"
#include "core/policy.h"

namespace difftop {

struct TrainedPolicy {
  std::unique_ptr<Policy> policy;
  TrainSummary summary;
};

struct PolicyEntry {
  std::string name;     // Policy::kind()
  std::string summary;  // one line for --help
  /// An untrained policy (initialized weights, identity normalizers) from the YAML at `config_path`
  /// (empty: the default config) for the observation mode, dims and action_dim in `metadata`.
  std::function<std::unique_ptr<Policy>(const std::string& config_path, const PolicyMetadata& metadata)> make;
  /// Trains on request.demos_path and writes request.out_dir (baselines/policy_checkpoint.h layout).
  std::function<TrainedPolicy(const TrainRequest& request)> train;
  /// Loads <dir>/checkpoint.h5 written by this policy.
  std::function<std::unique_ptr<Policy>(const std::string& dir)> load;
};

/// Every policy, in a fixed order.
const std::vector<PolicyEntry>& PolicyRegistry();
/// nullptr when `name` is not registered.
const PolicyEntry* FindPolicy(const std::string& name);
std::vector<std::string> RegisteredPolicyNames();

/// The entry of `kind`; ConfigError (at `where`, e.g. "--policy") listing the registered names otherwise.
const PolicyEntry& PolicyEntryOrThrow(const std::string& kind, const std::string& where = "--policy");
std::unique_ptr<Policy> MakePolicy(const std::string& kind, const std::string& config_path,
                                   const PolicyMetadata& metadata);
TrainedPolicy TrainPolicy(const std::string& kind, const TrainRequest& request);
/// Reads the checkpoint's policy_kind and loads it with that policy's loader (DataError for a missing
/// checkpoint or an unregistered kind).
std::unique_ptr<Policy> LoadPolicy(const std::string& dir);

}  // namespace difftop
