#pragma once
/// What every policy checkpoint directory holds besides its networks, so that `difftop eval` needs only
/// the directory: the policy kind, the observation mode and sizes, the resolved policy and task configs,
/// and the seeds the demonstrations came from (evaluation must not reuse them).
///
/// Directory layout (written by the trainer, baselines/trainer.h, and Policy::Save):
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
#include "core/obs_batch.h"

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

void WritePolicyMetadata(const PolicyMetadata& metadata, CheckpointWriter* writer);
/// DataError (naming the checkpoint and key) when a key is missing or malformed.
PolicyMetadata ReadPolicyMetadata(const CheckpointReader& reader);

}  // namespace difftop
