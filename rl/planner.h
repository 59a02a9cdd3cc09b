#pragma once
/// Planning over a learned latent model: the model interface a planner sees (PlanningModel) and the
/// planner interface (Planner) that MPPI implements (rl/mppi.h) and a trajectory optimizer can implement
/// too (issue 16's DiffTOP-RL: Levenberg-Marquardt over the same objective), so agents take either.
///
/// The objective of a plan a_0..a_{H-1} from latent z_0 (TD-MPC's estimate_value):
///   G = sum_{k<H} gamma^k R(z_k, a_k) + gamma^H V(z_H),  z_{k+1} = d(z_k, a_k),
///   V(z) = min(Q1, Q2)(z, pi(z)) (the agent's choice).
/// Columns are samples: Z is latent_dim x N, A is action_dim x N.

#include <Eigen/Core>

#include "core/rng.h"

namespace difftop {

/// A learned latent model as planners use it. Implementations keep their own scratch (not thread-safe).
class PlanningModel {
 public:
  virtual ~PlanningModel() = default;
  virtual int latent_dim() const = 0;
  virtual int action_dim() const = 0;
  /// Z_next = d(Z, A) and R = R(Z, A) (1 x N).
  virtual void Next(const Eigen::MatrixXf& Z, const Eigen::MatrixXf& A, Eigen::MatrixXf* Z_next,
                    Eigen::MatrixXf* R) = 0;
  /// The terminal value V(Z) (1 x N); the policy's noise, if any, from `rng`.
  virtual void Value(const Eigen::MatrixXf& Z, Rng* rng, Eigen::MatrixXf* V) = 0;
  /// The latent policy's actions (A x N, in [-1, 1]) with Gaussian exploration noise of std `noise_std`
  /// (0: the mean), drawn from `rng`.
  virtual void Policy(const Eigen::MatrixXf& Z, double noise_std, Rng* rng, Eigen::MatrixXf* A) = 0;
};

/// What one call to Plan is for.
struct PlanRequest {
  int horizon = 5;         // planning horizon H (may follow a schedule)
  double discount = 0.99;  // gamma
  double min_std = 0.05;   // lower bound of the sampling std (may follow a schedule)
  double policy_noise_std = 0.05;  // std of the noise on the policy's trajectories (TD-MPC: model.min_std)
  bool first_step = true;  // the first step of an episode: no warm start
  bool eval = false;       // evaluation: no exploration noise on the returned action
};

class Planner {
 public:
  virtual ~Planner() = default;
  /// The action (action_dim values in [-1, 1]) to take at latent z0.
  virtual Eigen::VectorXf Plan(PlanningModel* model, const Eigen::VectorXf& z0, const PlanRequest& request,
                               Rng* rng) = 0;
};

/// G for each column of the action sequence `actions` (H matrices, A x N) from latent columns Z0
/// (latent_dim x N): the objective in the file comment. NaN values are returned as 0 (as the reference).
Eigen::RowVectorXf EstimateValue(PlanningModel* model, const Eigen::MatrixXf& Z0,
                                 const std::vector<Eigen::MatrixXf>& actions, double discount, Rng* rng);

}  // namespace difftop
