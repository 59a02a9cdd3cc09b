#pragma once
/// Frozen base policies: policies that build on another one (Residual, DiffTOP's initializer,
/// IBC+Diffusion) load it from its checkpoint directory with LoadBasePolicy and query it with
/// ChunkedPolicy::PredictChunkFrom. Training a dependent policy copies the base's checkpoint directory
/// into <dir>/base/, so the dependent checkpoint is self-contained (eval needs only its directory).
///
/// Recurrent bases (bc_rnn, baselines/bc_rnn.h) keep state across predictions: every PredictChunkFrom
/// is their next step since Reset, so a dependent resets the base with its own Reset and queries it
/// exactly once per prediction, in order (with the base's horizon 1, once per environment step).
///
/// Adding a base-capable policy: one line in LoadBasePolicy (baselines/base_policy.cc).

#include <memory>
#include <string>
#include <vector>

#include "core/policy.h"

namespace difftop {

/// The chunked policy in checkpoint directory `dir` (its kind from the checkpoint's metadata).
/// DataError if it is missing, or if its kind cannot serve as a base (listing those that can).
std::unique_ptr<ChunkedPolicy> LoadBasePolicy(const std::string& dir);
/// Kinds LoadBasePolicy accepts.
std::vector<std::string> BasePolicyKinds();
/// Copies every file of checkpoint directory `from` into `to` (created; replaced if it exists).
void CopyCheckpointDir(const std::string& from, const std::string& to);

}  // namespace difftop
