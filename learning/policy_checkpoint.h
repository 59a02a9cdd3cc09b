#pragma once
/// What every policy checkpoint directory holds besides its networks, so that `difftop eval` needs only
/// the directory: the policy kind, the observation mode and sizes, the resolved policy and task configs,
/// and the seeds the demonstrations came from (evaluation must not reuse them).
///
/// Directory layout (written by the trainer, learning/trainer.h, and Policy::Save):
///   <dir>/checkpoint.h5    core/checkpoint.h file; /metadata/<key> as below, /networks, /normalizers, and
///                          after training /optimizers/train, /ema/train, /networks/train_weights
///   <dir>/config.yaml      the resolved run config (policy, observation mode, task, demos, policy config)
///   <dir>/task.yaml        the resolved task config
///   <dir>/train_log.jsonl  one JSON object per logged step
///
/// Metadata keys: policy_kind, observation_mode, config_yaml (the resolved policy config), task_name,
/// task_config_yaml, obs_dims_yaml (ObsDims), action_dim, train_seeds (comma-separated episode seeds of
/// the demonstrations), demos_path.

#include <cstdint>
#include <string>
#include <vector>

#include "core/checkpoint.h"
#include "core/dataset.h"
#include "core/obs_batch.h"
#include "core/yaml_io.h"

namespace difftop {

struct PolicyMetadata {
  std::string policy_kind;
  std::string observation_mode;
  std::string policy_config_yaml;
  std::string task_name;
  std::string task_config_yaml;
  ObsDims obs_dims;
  int action_dim = 0;
  std::vector<uint64_t> train_seeds;
  std::string demos_path;
};

/// <dir>/checkpoint.h5
std::string CheckpointPath(const std::string& dir);

/// The metadata of a policy of `kind` with resolved config `config_yaml`, trained on `data` under
/// `obs_mode`: its observation sizes, action_dim, the demonstrations' path and episode seeds.
PolicyMetadata MakePolicyMetadata(const std::string& kind, const std::string& config_yaml,
                                  const std::string& obs_mode, const DemoDataset& data,
                                  const std::string& task_name, const std::string& task_config_yaml);

void WritePolicyMetadata(const PolicyMetadata& metadata, CheckpointWriter* writer);
/// DataError (naming the checkpoint and key) when a key is missing or malformed.
PolicyMetadata ReadPolicyMetadata(const CheckpointReader& reader);
/// ReadPolicyMetadata, and a DataError naming the checkpoint unless it holds a policy of `kind` (the first
/// step of every policy's Load).
PolicyMetadata ReadPolicyMetadataOfKind(const CheckpointReader& reader, const std::string& kind);
/// The resolved policy config stored in the metadata (ConfigError located in the checkpoint's
/// /metadata/config_yaml if it does not parse as a Config).
template <class Config>
Config ReadPolicyConfig(const CheckpointReader& reader, const PolicyMetadata& metadata) {
  return LoadYamlString<Config>(metadata.policy_config_yaml, reader.path() + ":/metadata/config_yaml",
                                metadata.policy_kind);
}

/// /normalizers of a policy checkpoint: "proprio", "state" (when the mode has state) and an identity
/// "action" normalizer of action_dim values.
void WriteObsNormalizers(const ObsNormalizers& normalizers, int action_dim, CheckpointWriter* writer);
ObsNormalizers ReadObsNormalizers(const CheckpointReader& reader, const ObsDims& dims);

}  // namespace difftop
