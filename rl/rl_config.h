#pragma once
/// The YAML config of an RL run (rl/configs/tdmpc.yaml): the agent's model, its planner, its training
/// and the online loop. In-class defaults are the reference TD-MPC's (GPU-sized), except the encoder's,
/// which are perception/'s; rl/configs/tdmpc_paper.yaml states the reference's in full and
/// rl/configs/tdmpc.yaml is the CPU-sized default (docs/rl.md).

#include <cmath>
#include <memory>
#include <optional>
#include <string>

#include "rl/online_loop.h"
#include "rl/tdmpc_agent.h"

namespace difftop {

struct RlConfig {
  TdmpcConfig model;
  MppiConfig planner;
  TdmpcTrainConfig train;
  LoopConfig loop;
  /// DiffTOP-RL's planner and policy-gradient loss (rl/difftop_rl.h; rl/configs/difftop_rl.yaml). Absent
  /// from TD-MPC configs; --agent difftop_rl without it takes the defaults.
  std::optional<DifftopRlConfig> difftop;

  template <class A>
  void Serialize(A* a) {
    a->Visit("model", &model);
    a->Visit("planner", &planner);
    a->Visit("train", &train);
    a->Visit("loop", &loop);
    a->Visit("difftop", &difftop);
  }
};

/// Fills what a config leaves to be derived: DiffTOP-RL's residual offsets (rl/return_residual.h), the
/// bounds of a transition's reward and of a value when every control step's reward is in [0, 1] (every
/// registered task's: docs/rewards.md): reward_offset = loop.action_repeat, value_offset = reward_offset /
/// (1 - model.discount), rounded to 1e-6 so that the resolved config reads as the numbers (200, not
/// 199.99999999999983). Offsets the config states are kept. Idempotent.
inline void ResolveRlConfig(RlConfig* config) {
  if (!config->difftop) return;
  ReturnResidualConfig& r = config->difftop->residual;
  if (!r.reward_offset) r.reward_offset = static_cast<double>(config->loop.action_repeat);
  if (!r.value_offset && config->model.discount < 1.0) {
    r.value_offset = std::round(*r.reward_offset / (1.0 - config->model.discount) * 1e6) / 1e6;
  }
}

/// What `difftop rl` and the RL suite planner do to an agent's loaded config, so that a suite cell's
/// fingerprint is the resolved config its run uses: DiffTOP-RL without a `difftop` section takes the
/// defaults, then ResolveRlConfig. Returns false (and changes nothing) when an agent other than
/// difftop_rl has a `difftop` section, which it would ignore: the caller refuses that config.
inline bool CompleteRlConfig(const std::string& kind, RlConfig* config) {
  if (kind != "difftop_rl" && config->difftop) return false;
  if (kind == "difftop_rl" && !config->difftop) config->difftop = DifftopRlConfig{};
  ResolveRlConfig(config);
  return true;
}

/// The agents `difftop rl --agent` offers.
inline std::vector<std::string> RlAgentKinds() { return {"tdmpc", "difftop_rl"}; }

/// The agent of kind `kind` (one of RlAgentKinds(); std::invalid_argument otherwise).
inline std::unique_ptr<RlAgent> MakeRlAgent(const std::string& kind, const RlConfig& config,
                                            const std::string& obs_mode, const ObsDims& dims, int action_dim,
                                            uint64_t seed) {
  if (kind == "tdmpc") {
    return std::make_unique<TdmpcAgent>(config.model, config.planner, config.train, obs_mode, dims,
                                        action_dim, seed);
  }
  if (kind == "difftop_rl") {
    RlConfig resolved = config;
    CompleteRlConfig(kind, &resolved);  // always true for difftop_rl
    return std::make_unique<TdmpcAgent>(resolved.model, resolved.planner, resolved.train, *resolved.difftop,
                                        obs_mode, dims, action_dim, seed);
  }
  throw std::invalid_argument("MakeRlAgent: unknown agent '" + kind + "'");
}

}  // namespace difftop
