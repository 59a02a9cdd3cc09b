#pragma once
/// The online RL loop: act in an environment, store episodes in the replay buffer, update the agent,
/// evaluate periodically, checkpoint, and resume a killed run exactly.
///
///   OnlineLoop loop(&env, &agent, config, options);
///   LoopSummary s = loop.Run();      // or options.resume = true to continue from options.out_dir
///
/// Replay: the buffer samples as the agent asks (RlAgent::replay_sampling: uniform or prioritized).
/// Steps. `env_step` counts environment (control) steps; the agent acts every action_repeat of them (the
/// action is repeated and the rewards summed: one buffer transition). The first seed_steps environment
/// steps take uniform random actions. Episodes always run to their end; the run stops at the first
/// episode end with env_step >= total_steps.
/// Updates (as the reference): none before seed_steps; at the first episode end past it, one update per
/// transition in the buffer (pretraining); afterwards one per transition of each new episode.
/// Evaluation: when env_step passes a multiple of eval_every, eval_episodes episodes on the seeds
/// options.eval_seed(0..eval_episodes-1) without exploration; return and success are averaged.
/// Checkpoints (at episode ends, when env_step passes a multiple of checkpoint_every, and at the end):
/// out_dir/checkpoint.h5 (agent, loop counters, the log so far) and out_dir/buffer_<env_step>.h5 (the
/// replay buffer), both written atomically: the buffer first, then the checkpoint that names it, then the
/// previous buffer file is removed, so a run killed at any moment resumes from its last checkpoint.
/// Determinism: randomness is drawn from streams derived from (seed, purpose, index): the actions of
/// environment step k, update number u and evaluation step (k, episode, t) each get their own Rng, so no
/// generator state has to be saved and a resumed run continues exactly as the uninterrupted one (same
/// weights, same log, except wall time and the evaluation the stopped run made at its end). Log:
/// train_log.jsonl, one line per episode: {"env_step", "episode", "return", "success" (at the episode's end),
/// "success_once", "length", "updates", "model_loss", "pi_loss", "grad_norm", "wall_s"}, the compute "act_ms"
/// (mean per planned action) and "update_ms" (mean per update) when there were any, and, after an evaluation,
/// "eval_return", "eval_success", "eval_success_once". Times (wall_s, act_ms, update_ms) are measured on a
/// steady clock and only reported: nothing depends on them.

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "core/json_io.h"
#include "core/observation.h"
#include "core/yaml_io.h"
#include "rl/agent.h"
#include "rl/replay_buffer.h"

namespace difftop {

/// One environment step as the loop sees it.
struct RlStep {
  Observation observation;
  double reward = 0.0;
  bool done = false;
  bool success = false;  // the success condition now
};

/// The environment the loop steps (apps/ adapts envs/'s Env; tests use toy environments).
class RlEnv {
 public:
  virtual ~RlEnv() = default;
  virtual Observation Reset(uint64_t seed) = 0;
  /// action_dim() values in [-1, 1].
  virtual RlStep Step(const Eigen::VectorXf& action) = 0;
  virtual int action_dim() const = 0;
  virtual ObsDims dims() const = 0;
};

struct LoopConfig {
  int64_t seed_steps = 5000;
  int action_repeat = 2;
  int64_t eval_every = 10000;  // 0: only at the end
  int eval_episodes = 10;
  int64_t checkpoint_every = 10000;  // 0: only at the end
  /// Replay capacity in transitions (0: every transition of the run).
  int64_t buffer_capacity = 0;

  template <class A>
  void Serialize(A* a) {
    a->Visit("seed_steps", &seed_steps, Constraint::NonNegative());
    a->Visit("action_repeat", &action_repeat, Constraint::Range(1, 1000));
    a->Visit("eval_every", &eval_every, Constraint::NonNegative());
    a->Visit("eval_episodes", &eval_episodes, Constraint::Range(0, 100000));
    a->Visit("checkpoint_every", &checkpoint_every, Constraint::NonNegative());
    a->Visit("buffer_capacity", &buffer_capacity, Constraint::NonNegative());
  }
};

struct LoopOptions {
  int64_t total_steps = 0;
  uint64_t seed = 0;
  std::string out_dir;
  bool resume = false;
  /// Episode seeds: training episode i, evaluation episode j.
  std::function<uint64_t(int64_t)> train_seed;
  std::function<uint64_t(int64_t)> eval_seed;
  /// Called after every logged episode with its log line (progress display).
  std::function<void(const Json&)> on_episode;
};

struct LoopSummary {
  int64_t env_steps = 0;
  int64_t episodes = 0;
  int64_t updates = 0;
  double wall_s = 0.0;
  std::optional<double> final_eval_return, final_eval_success;
  bool resumed = false;
  int64_t resumed_from_step = 0;
};

/// The mean return and success rates of `episodes` evaluation episodes (seeds eval_seed(0..episodes-1))
/// without exploration, each action repeated action_repeat times; randomness from
/// StreamRng(seed, "eval", ...) keyed by env_step, the episode and its step.
struct EvalResult {
  double mean_return = 0.0;
  double success = 0.0;       // at the episode's end
  double success_once = 0.0;  // at some step
  int episodes = 0;
};
EvalResult EvaluateAgent(RlEnv* env, RlAgent* agent, const std::function<uint64_t(int64_t)>& eval_seed,
                         int episodes, int action_repeat, int64_t env_step, uint64_t seed);

/// Paths inside a run directory.
std::string RlCheckpointPath(const std::string& out_dir);
/// The replay buffer saved at environment step `env_step` (the checkpoint names the one it goes with).
std::string RlBufferPath(const std::string& out_dir, int64_t env_step);
std::string RlLogPath(const std::string& out_dir);

/// The Rng of (seed, purpose, index): the loop's streams (see the file comment).
Rng StreamRng(uint64_t seed, const std::string& purpose, uint64_t index);

class OnlineLoop {
 public:
  /// Throws std::invalid_argument for a config that breaks its constraints, total_steps < 1, missing
  /// seed functions or an empty out_dir.
  OnlineLoop(RlEnv* env, RlAgent* agent, const LoopConfig& config, LoopOptions options);
  LoopSummary Run();

 private:
  struct Counters {
    int64_t env_step = 0;
    int64_t episode = 0;
    double wall_offset_s = 0.0;
  };
  RlEpisode RunTrainingEpisode(Json* line);
  void UpdateAgent(int new_transitions, Json* line);
  void Evaluate(Json* line);
  void SaveCheckpoint(double wall_s) const;
  void Resume();
  bool Passed(int64_t every, int64_t before) const;

  RlEnv* env_;
  RlAgent* agent_;
  LoopConfig config_;
  LoopOptions options_;
  ReplayBuffer buffer_;
  Counters counters_;
  std::vector<std::string> log_lines_;
  std::optional<double> last_eval_return_, last_eval_success_;
};

}  // namespace difftop
