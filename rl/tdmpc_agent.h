#pragma once
/// TD-MPC as an RlAgent: TdmpcModel (rl/tdmpc_model.h) with its optimizers, the EMA target networks, the
/// exploration and horizon schedules, and a Planner (MPPI, rl/mppi.h) that plans over the model as a
/// PlanningModel.
///
/// One update (the reference's TDMPC.update): sample B sequences of H steps; compute the TD targets and
/// the target latents without gradient; one Adam step on the model loss (encoder, dynamics, reward, Q1,
/// Q2; gradient norm clipped); one Adam step on the pi loss over the detached latents z_0..z_H; every
/// target_update_every updates, target = (1 - tau) target + tau online (encoder, Q1, Q2). With
/// train.per.alpha > 0 the buffer samples by priority, the model loss weights each sequence by its
/// importance weight, and the sampled starts' priorities become their TD errors (TdmpcLosses::td_error,
/// computed before the Adam step, as the reference).
/// Acting: z = h(o), then the planner with horizon round(horizon_schedule(step)) (at most model.horizon)
/// and sampling std floor std_schedule(step).
///
/// DiffTOP-RL (rl/difftop_rl.h) is the same agent built with a DifftopRlConfig: kind "difftop_rl", the LM
/// planner (or MPPI, difftop.planner), and with difftop.pg_loss the policy-gradient loss through the
/// solver added to the model loss's gradient (dynamics, reward, critics, encoder through z_0) and to pi's,
/// before the two Adam steps, on the latents z_0 of the same batch.

#include <memory>
#include <optional>

#include "core/nn/optim.h"
#include "rl/agent.h"
#include "rl/difftop_rl.h"
#include "rl/mppi.h"
#include "rl/planner.h"
#include "rl/tdmpc_model.h"

namespace difftop {

/// start + (end - start) * min(1, step / steps) (steps 0: end).
struct LinearSchedule {
  double start = 0.0;
  double end = 0.0;
  int64_t steps = 0;
  double At(int64_t step) const;
  template <class A>
  void Serialize(A* a) {
    a->Visit("start", &start);
    a->Visit("end", &end);
    a->Visit("steps", &steps, Constraint::NonNegative());
  }
};

struct TdmpcTrainConfig {
  int batch_size = 512;
  nn::AdamConfig optimizer = [] {
    nn::AdamConfig c;
    c.lr = 1e-3;
    c.grad_clip_norm = 10.0;
    return c;
  }();
  double tau = 0.01;
  int target_update_every = 2;
  /// Lower bound of MPPI's sampling std against environment steps.
  LinearSchedule std_schedule{0.5, 0.05, 25000};
  /// Planning horizon against environment steps (rounded, capped at model.horizon).
  LinearSchedule horizon_schedule{1.0, 5.0, 25000};
  /// Prioritized replay (rl/replay_buffer.h). Default uniform (alpha 0), unlike the reference's 0.6 / 0.4
  /// (rl/configs/tdmpc_paper.yaml and tdmpc_per.yaml set those).
  PerConfig per;

  template <class A>
  void Serialize(A* a) {
    a->Visit("batch_size", &batch_size, Constraint::Range(1, 100000));
    a->Visit("optimizer", &optimizer);
    a->Visit("tau", &tau, Constraint::Range(0.0, 1.0));
    a->Visit("target_update_every", &target_update_every, Constraint::Range(1, 1000000));
    a->Visit("std_schedule", &std_schedule);
    a->Visit("horizon_schedule", &horizon_schedule);
    a->Visit("per", &per);
  }
};

class TdmpcAgent final : public RlAgent, public PlanningModel {
 public:
  /// `seed` initializes the networks.
  TdmpcAgent(const TdmpcConfig& model, const MppiConfig& planner, const TdmpcTrainConfig& train,
             const std::string& obs_mode, const ObsDims& dims, int action_dim, uint64_t seed);
  /// DiffTOP-RL: the same, with `difftop`'s planner and policy-gradient loss.
  TdmpcAgent(const TdmpcConfig& model, const MppiConfig& planner, const TdmpcTrainConfig& train,
             const DifftopRlConfig& difftop, const std::string& obs_mode, const ObsDims& dims, int action_dim,
             uint64_t seed);

  std::string kind() const override { return difftop_ ? "difftop_rl" : "tdmpc"; }
  Eigen::VectorXf Act(const Observation& obs, int64_t env_step, bool first_step, bool eval,
                      Rng* rng) override;
  ReplaySampling replay_sampling() const override { return {train_.per, model_.config().horizon}; }
  RlUpdateInfo Update(ReplayBuffer* buffer, int64_t env_step, Rng* rng) override;
  /// DiffTOP-RL with pg_schedule: episode: one step of the PG loss's own Adam on the episode's states.
  bool EndEpisode(const RlEpisode& episode, int64_t env_step, RlUpdateInfo* info) override;
  int64_t updates() const override { return updates_; }
  void Save(CheckpointWriter* writer) const override;
  void Load(const CheckpointReader& reader) override;

  // PlanningModel (the planner's view).
  int latent_dim() const override { return model_.latent_dim(); }
  int action_dim() const override { return model_.action_dim(); }
  void Next(const Eigen::MatrixXf& Z, const Eigen::MatrixXf& A, Eigen::MatrixXf* Z_next,
            Eigen::MatrixXf* R) override;
  void Value(const Eigen::MatrixXf& Z, Rng* rng, Eigen::MatrixXf* V) override;
  void Policy(const Eigen::MatrixXf& Z, double noise_std, Rng* rng, Eigen::MatrixXf* A) override;

  TdmpcModel<float>& model() { return model_; }
  const TdmpcModel<float>& model() const { return model_; }
  /// The planning horizon at an environment step.
  int PlanHorizon(int64_t env_step) const;
  /// The LM planner (DiffTOP-RL with planner: lm), else null.
  const LmPlanner* lm_planner() const { return lm_planner_; }

 private:
  // DiffTOP-RL's PG loss on the first columns of z_0: dL/dz_0 (L x B) for ModelLoss, the problem's
  // parameter gradient into pg_grad_.
  void PgAdjoint(const Eigen::MatrixXf& z0, int64_t env_step, Eigen::MatrixXf* dz0, RlUpdateInfo* info);
  // The tensors of pg_adam_'s vector: the model's, then pi's.
  std::vector<nn::ParameterTensor> PgTensors() const;

  TdmpcModel<float> model_;
  TdmpcTrainConfig train_;
  ObsDims dims_;
  std::optional<DifftopRlConfig> difftop_;
  std::unique_ptr<Planner> planner_;
  const LmPlanner* lm_planner_ = nullptr;
  std::unique_ptr<PolicyGradientLoss<float>> pg_;
  Eigen::VectorXf pg_grad_;  // [dynamics, reward, q1, q2, pi] of the last PG loss
  nn::Adam<float> model_adam_, pi_adam_;
  std::optional<nn::Adam<float>> pg_adam_;  // pg_schedule: episode, over [model parameters, pi]
  nn::Ema<float> target_ema_;
  int64_t updates_ = 0;
  SequenceBatch batch_;
  ObsBatch obs_, episode_obs_;
};

}  // namespace difftop
