#pragma once
/// The YAML config of an RL run (rl/configs/tdmpc.yaml): the agent's model, its planner, its training
/// and the online loop. In-class defaults are the reference TD-MPC's (GPU-sized), except the encoder's,
/// which are perception/'s; rl/configs/tdmpc_paper.yaml states the reference's in full and
/// rl/configs/tdmpc.yaml is the CPU-sized default (docs/rl.md).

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
    return std::make_unique<TdmpcAgent>(config.model, config.planner, config.train,
                                        config.difftop.value_or(DifftopRlConfig{}), obs_mode, dims, action_dim,
                                        seed);
  }
  throw std::invalid_argument("MakeRlAgent: unknown agent '" + kind + "'");
}

}  // namespace difftop
