#pragma once
/// DiffTOP-RL (Wan et al., the RL half of DiffTOP / DiffTORI, on TD-MPC): the same TOLD model and losses
/// as TD-MPC (rl/tdmpc_model.h), plus
///   planning:  the action sequence is the Levenberg-Marquardt solution of max_A G(A) over the learned
///              latent model (rl/return_residual.h: the return as square-root residuals), in the box
///              [-1, 1], started from pi's rollout a_k = pi(z_k) along the model; the first action is
///              executed (plus N(0, std_schedule(step)^2) exploration noise when training);
///   loss:      L_pg = -pg_coef mean_n min(Q1, Q2)(z_n, a*_0(theta, z_n)) over the first pg_batch_size
///              latents z_n = h(o_0) of the update's batch, differentiated through the solver (policy/'s
///              backward modes) into the dynamics, reward, Q1, Q2 and pi parameters of the problem and,
///              through z_n, into the encoder. The outer critic that scores a*_0 is held fixed (its
///              parameters and its z input get no gradient, as in TD-MPC's pi loss): the loss trains the
///              model to produce solutions the critic values, not the critic to value them higher.
/// Ablations (config switches): pg_loss: false (LM planning only: TD-MPC's losses) and planner: mppi
/// (act with MPPI, rl/mppi.h, while training with the PG loss).
///
/// The dynamics, reward and critics have a parameter gradient from both the model loss and L_pg; pi from
/// its own loss and L_pg (through the terminal value and, in the unrolled modes, the initializer: dL/dA_init
/// goes back through pi's rollout into pi, the dynamics and z_0; the implicit modes give no initializer
/// gradient: the optimum does not depend on where the solve starts).

#include <algorithm>
#include <memory>
#include <optional>
#include <vector>

#include "core/yaml_io.h"
#include "policy/trajectory_optimizer.h"
#include "rl/planner.h"
#include "rl/return_residual.h"
#include "rl/tdmpc_model.h"

namespace difftop {

enum class RlPlannerKind { kLm, kMppi };
DIFFTOP_ENUM_NAMES(RlPlannerKind, {RlPlannerKind::kLm, "lm"}, {RlPlannerKind::kMppi, "mppi"})

/// How L_pg is scaled: none (pg_coef alone), or q: divided by max(1, mean_n |min(Q1, Q2)(z_n, pi(z_n))|)
/// over the problems of the update (a constant of the gradient), so that its size does not grow with
/// the task's returns (TD-MPC2 scales its policy loss by a running scale of Q for the same reason).
enum class PgScale { kNone, kQ };
DIFFTOP_ENUM_NAMES(PgScale, {PgScale::kNone, "none"}, {PgScale::kQ, "q"})

/// The parts of the model that L_pg's gradient updates (DifftopRlConfig::pg_into): the encoder (through
/// dL/dz_0), the problem's dynamics, reward, twin critics (their terminal value) and pi (the terminal
/// value's action and, in the unrolled modes, the initializer).
enum class PgTarget { kEncoder, kDynamics, kReward, kQ, kPi };
DIFFTOP_ENUM_NAMES(PgTarget, {PgTarget::kEncoder, "encoder"}, {PgTarget::kDynamics, "dynamics"},
                   {PgTarget::kReward, "reward"}, {PgTarget::kQ, "q"}, {PgTarget::kPi, "pi"})

/// When L_pg trains (DifftopRlConfig::pg_schedule). update: at every update, on the first pg_batch_size
/// latents of the batch, its gradient joining the model loss's before their Adam step and clip. episode
/// (the DiffTORI authors' code): once per collected training episode, before the episode's updates, on the
/// latents h(o_t) of the observations its actions were chosen at, by an Adam of its own (the model
/// optimizer's lr) with its own clip (pg_grad_clip_norm).
enum class PgSchedule { kUpdate, kEpisode };
DIFFTOP_ENUM_NAMES(PgSchedule, {PgSchedule::kUpdate, "update"}, {PgSchedule::kEpisode, "episode"})

struct DifftopRlConfig {
  /// How the agent acts: lm (the paper) or mppi (the ablation; the PG loss still solves with LM).
  RlPlannerKind planner = RlPlannerKind::kLm;
  /// The policy-gradient loss through the solver (false: the ablation "planning by LM only").
  bool pg_loss = true;
  double pg_coef = 0.1;
  /// Latents of each update's batch that get a PG solve (the first ones: the batch is random).
  int pg_batch_size = 32;
  PgScale pg_scale = PgScale::kNone;
  /// Where L_pg's gradient goes; absent: every part (encoder, dynamics, reward, q, pi). The loss and its
  /// full gradient are computed either way; the parts left out keep only their own losses' gradients.
  /// (An option, not a list with that default, so that configs without it keep their text, and with it
  /// the fingerprints of the suites run before it existed.)
  std::optional<std::vector<PgTarget>> pg_into;
  /// When L_pg trains; absent: update. (These three are options for the same reason as pg_into.)
  std::optional<PgSchedule> pg_schedule;
  /// Environment steps before which there is no PG loss (the authors' code: 6000 control steps); absent: 0.
  std::optional<int64_t> pg_start;
  /// The episode schedule's gradient-norm clip; absent: 100 (the authors' grad_clip_norm_a).
  std::optional<double> pg_grad_clip_norm;
  PgSchedule schedule() const { return pg_schedule.value_or(PgSchedule::kUpdate); }
  /// Whether the PG loss trains at environment step `env_step`.
  bool PgActive(int64_t env_step) const { return pg_loss && env_step >= pg_start.value_or(0); }
  /// Whether the PG gradient reaches part `t` (pg_into absent: every part).
  bool PgInto(PgTarget t) const {
    return !pg_into || std::find(pg_into->begin(), pg_into->end(), t) != pg_into->end();
  }
  SolverConfig solver = [] {
    SolverConfig c;
    c.max_iterations = 10;
    c.damping = 1.0;
    return c;
  }();
  BackwardConfig backward = [] {
    BackwardConfig c;
    c.mode = BackwardMode::kImplicitGn;
    c.implicit_damping = 1.0;
    return c;
  }();
  ReturnResidualConfig residual;

  template <class A>
  void Serialize(A* a) {
    a->Visit("planner", &planner);
    a->Visit("pg_loss", &pg_loss);
    a->Visit("pg_coef", &pg_coef, Constraint::NonNegative());
    a->Visit("pg_batch_size", &pg_batch_size, Constraint::Range(1, 100000));
    a->Visit("pg_scale", &pg_scale);
    a->Visit("pg_into", &pg_into, Constraint::NonEmpty());
    a->Visit("pg_schedule", &pg_schedule);
    a->Visit("pg_start", &pg_start, Constraint::NonNegative());
    a->Visit("pg_grad_clip_norm", &pg_grad_clip_norm, Constraint::NonNegative());
    a->Require(!pg_grad_clip_norm || schedule() == PgSchedule::kEpisode,
               "pg_grad_clip_norm is the episode schedule's own clip: set pg_schedule: episode or remove it "
               "(the update schedule shares train.optimizer's clip)");
    a->Visit("solver", &solver);
    a->Visit("backward", &backward);
    a->Visit("residual", &residual);
    a->Require(!pg_into || [&] {
      std::vector<PgTarget> t = *pg_into;
      std::sort(t.begin(), t.end());
      return std::adjacent_find(t.begin(), t.end()) == t.end();
    }(), "pg_into lists a part twice: list each part once");
    a->Require(solver.action_lower == -1.0 && solver.action_upper == 1.0,
               "the actions are normalized: keep solver.action_lower = -1 and action_upper = 1");
  }
};

/// One ReturnResidual and its TrajectoryOptimizer per planning horizon (the horizon follows a
/// schedule), made on first use, over fixed networks.
template <class T>
class ReturnSolvers {
 public:
  ReturnSolvers(const DifftopRlConfig& config, const ReturnNetworks<T>& nets)
      : config_(config), nets_(nets) {}
  struct Entry {
    std::unique_ptr<ReturnResidual<T>> residual;
    std::unique_ptr<TrajectoryOptimizer<T>> optimizer;
  };
  /// The solver of horizon H and discount gamma (a different gamma rebuilds it).
  Entry& At(int horizon, double discount);
  const ReturnNetworks<T>& networks() const { return nets_; }

 private:
  DifftopRlConfig config_;
  ReturnNetworks<T> nets_;
  std::vector<Entry> entries_;  // index: horizon
  std::vector<double> discounts_;
};

/// The LM planner over a TD-MPC model's networks: Plan ignores the PlanningModel's functions (it reads
/// the networks given here) but keeps the Planner interface, so agents take MPPI or LM alike.
class LmPlanner final : public Planner {
 public:
  LmPlanner(const DifftopRlConfig& config, const ReturnNetworks<float>& nets);
  Eigen::VectorXf Plan(PlanningModel* model, const Eigen::VectorXf& z0, const PlanRequest& request,
                       Rng* rng) override;
  /// The last solve and its start (pi's rollout), for tests and logs.
  const SolveSummary& last_summary() const { return summary_; }
  const Eigen::VectorXf& last_solution() const { return a_star_; }
  const Eigen::VectorXf& last_init() const { return a_init_; }
  int64_t solver_failures() const { return failures_; }

 private:
  ReturnSolvers<float> solvers_;
  SolveSummary summary_;
  Eigen::VectorXf a_star_, a_init_;
  int64_t failures_ = 0;
};

/// What one PG loss computed.
struct PgStats {
  int problems = 0;
  int solver_failures = 0;    // solves that fell back to pi's rollout (no gradient)
  int backward_failures = 0;  // backward passes that gave no gradient
  double mean_iterations = 0.0;
};

/// L_pg through the solver on a TD-MPC model (the file comment). T = float for training, double for the
/// finite-difference tests.
template <class T>
class PolicyGradientLoss {
 public:
  using Matrix = nn::Matrix<T>;
  using Vector = nn::Vector<T>;
  /// `model` must outlive this object (its networks are read at every call).
  PolicyGradientLoss(const DifftopRlConfig& config, TdmpcModel<T>* model);
  /// L_pg for the latent columns Z0 (L x N) with planning horizon `horizon`: returns
  /// -coef / (N scale) sum_n min(Q1, Q2)(z_n, a*_0(z_n)) (scale: 1, or the pg_scale q of the config); writes
  /// dL/dZ0 (L x N) to *dZ0 and ACCUMULATES dL/dtheta into *grad in the layout [dynamics, reward, q1, q2, pi]
  /// (num_parameters()); either may be null.
  double Compute(const Matrix& Z0, int horizon, double coef, Matrix* dZ0, Vector* grad,
                 PgStats* stats = nullptr);
  nn::Index num_parameters() const;

 private:
  // dL/dA* for a solution A* from z (the fixed outer critic at a*_0); returns the loss term.
  double OuterCritic(const Vector& z, const Vector& a_star, T weight, Vector* dL_dA);
  // pi's rollout from z (the solve's initializer) with its own workspaces, and the reverse pass of
  // dL/dA_init through it (the unrolled modes): accumulates into *grad (pi, dynamics) and *dz.
  Vector Rollout(const Vector& z, int horizon);
  void RolloutBackward(const Vector& dL_dinit, Vector* grad, Vector* dz);
  DifftopRlConfig config_;
  TdmpcModel<T>* model_;
  ReturnSolvers<T> solvers_;
  std::vector<typename nn::Sequential<T>::Workspace> roll_pi_ws_, roll_dyn_ws_;
  Vector roll_g_dyn_, roll_g_pi_;
};

/// Zeroes the parts of a PolicyGradientLoss gradient ([dynamics, reward, q1, q2, pi]) that
/// config.pg_into leaves out.
template <class T>
void MaskPgGradient(const DifftopRlConfig& config, const TdmpcModel<T>& model, nn::Vector<T>* grad);

/// The episode schedule's loss: L_pg (coef: config.pg_coef) over z = h(o) for every observation window of
/// `obs`, differentiated through the solver and the encoder. Accumulates dL/dtheta into *grad_model
/// (model_parameters()'s layout, [encoder, dynamics, reward, q1, q2]) and *grad_pi, the parts outside
/// config.pg_into left out; returns the loss.
template <class T>
double EpisodePgLoss(const DifftopRlConfig& config, TdmpcModel<T>* model, PolicyGradientLoss<T>* pg,
                     const ObsBatchT<T>& obs, int horizon, nn::Vector<T>* grad_model, nn::Vector<T>* grad_pi,
                     PgStats* stats = nullptr);

extern template class ReturnSolvers<float>;
extern template class ReturnSolvers<double>;
extern template class PolicyGradientLoss<float>;
extern template class PolicyGradientLoss<double>;

}  // namespace difftop
