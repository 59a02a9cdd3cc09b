#pragma once
/// DiffTOP-RL's planning problem (Wan et al., on TD-MPC's latent model): the return of an action sequence
/// A = (a_0 .. a_{H-1}) from latent z_0,
///   G(A) = sum_{k<H} gamma^k R(z_k, a_k) + gamma^H V(z_H),  z_{k+1} = d(z_k, a_k),
///   V(z) = min(Q1, Q2)(z, pi(z))   (the branch of the smaller critic at the point; no policy noise)
/// written as residuals for policy/'s Levenberg-Marquardt solver (policy/trajectory_optimizer.h), one per
/// step and one for the terminal value (the square-root form):
///   r_k = gamma^(k/2) sqrt(2 (c_R - R(z_k, a_k))),   k = 0 .. H-1
///   r_H = gamma^(H/2) sqrt(2 (c_V - V(z_H)))
/// so that 1/2 ||r||^2 = sum_k gamma^k c_R + gamma^H c_V - G(A): minimizing the squares is maximizing
/// the return exactly, whatever the offsets, and the gradient J^T r = -dG/dA exactly. The offsets only
/// shape LM's Gauss-Newton model J^T J = sum_k gamma^k g_k g_k^T / (2 (c_R - R_k)) (g_k = dR_k/dA): for a
/// reward that is a concave quadratic with its maximum at c_R that model is the exact Hessian (one step
/// to the optimum); offsets far above the reward give small curvature and LM tends to gradient ascent.
/// docs/rl.md compares this with the linear form gamma^(k/2) (c - R_k), whose optimum moves with c.
///
/// Offsets: each solve (SetAnchor, called by the optimizer with the initial actions) sets
///   c_R = max(reward_offset, max_k R_k(A_init) + offset_margin),  c_V = max(value_offset, V(A_init) +
///   offset_margin)
/// so they are above the rewards of the start. They are constants of A and of every gradient (in the
/// implicit backward modes the gradient does not depend on them: R^T J v = -dG/dA v). A point where a
/// reward or the value reaches its offset has no real residual: Evaluate returns false (Ceres rejects
/// that step and shrinks its trust region).
///
/// Parameters (theta, one flat vector): [dynamics, reward, q1, q2, pi] of the networks given (not owned;
/// TdmpcModel's, see ReturnNetworksOf). Context: z_0 (latent_dim); no CVAE latent.

#include <optional>
#include <vector>

#include "core/yaml_io.h"
#include "policy/residual_problem.h"
#include "rl/tdmpc_model.h"

namespace difftop {

/// The networks of the return (TdmpcModel's layout: d, R, Q1, Q2 take [z; a], pi takes z).
template <class T>
struct ReturnNetworks {
  const nn::Sequential<T>* dynamics = nullptr;
  const nn::Sequential<T>* reward = nullptr;
  const nn::Sequential<T>* q1 = nullptr;
  const nn::Sequential<T>* q2 = nullptr;
  const nn::Sequential<T>* pi = nullptr;
  int latent_dim = 0;
  int action_dim = 0;
};

/// The online networks of a TD-MPC model.
template <class T>
ReturnNetworks<T> ReturnNetworksOf(const TdmpcModel<T>& model) {
  return {&model.dynamics(), &model.reward(),    &model.q1(),       &model.q2(),
          &model.pi(),       model.latent_dim(), model.action_dim()};
}

struct ReturnResidualConfig {
  /// Floors of c_R (per-transition reward) and c_V (value); see the file comment. Left out, they are the
  /// bounds of the task's rewards: every task's reward is in [0, 1] per control step (docs/rewards.md), so
  /// an RL config resolves them to loop.action_repeat and action_repeat / (1 - discount)
  /// (ResolveRlConfig, rl/rl_config.h; written into the run's config.yaml). A residual built without them
  /// takes 1 and 1 / (1 - gamma) (one control step per transition).
  std::optional<double> reward_offset;
  std::optional<double> value_offset;
  double offset_margin = 1.0;

  template <class A>
  void Serialize(A* a) {
    a->Visit("reward_offset", &reward_offset);
    a->Visit("value_offset", &value_offset);
    a->Visit("offset_margin", &offset_margin, Constraint::Positive());
  }
};

template <class T>
class ReturnResidual final : public ResidualProblem<T> {
 public:
  using Vec = nn::Vector<T>;
  using Mat = nn::Matrix<T>;

  /// Throws std::invalid_argument for missing networks, mismatched sizes or horizon < 1.
  ReturnResidual(const ReturnNetworks<T>& nets, int horizon, double discount,
                 const ReturnResidualConfig& config);

  int num_actions() const override { return horizon_ * na_; }
  int num_residuals() const override { return horizon_ + 1; }
  nn::Index num_parameters() const override;
  int context_dim() const override { return nz_; }
  int cvae_dim() const override { return 0; }
  int horizon() const { return horizon_; }

  void SetContext(const Vec& z0, const Vec& c) override;
  /// Sets the offsets from the rewards and value at A_init (file comment; the floors where those are not
  /// finite).
  void SetAnchor(const Vec& A_init) override;
  /// Sets the offsets directly (tests).
  void SetOffsets(double reward_offset, double value_offset);
  double reward_offset() const { return c_r_; }
  double value_offset() const { return c_v_; }

  bool Evaluate(const Vec& A, Vec* R, Mat* J) override;
  bool JacobianAtLastPoint(Mat* J) override;
  uint64_t generation() const override { return generation_; }
  void TangentBackward(const Vec& A, const Mat& V, const Mat& Rbar, const Mat& Rdotbar, Mat* Abar, Mat* z0bar,
                       Mat* cbar, Vec* grad) override;

  /// G(A) from the current context (no offsets involved); NaN if not finite.
  double Return(const Vec& A);
  /// The policy's rollout from the current context: a_k = pi(z_k), z_{k+1} = d(z_k, a_k) (num_actions).
  Vec PolicyRollout();

 private:
  using Ws = typename nn::Sequential<T>::Workspace;
  // Forward pass at A (one column): fills z_, y_ (the H rewards and the value) and the workspaces.
  bool Forward(const Vec& A);
  void Tangent(Mat* J);
  // The residual transform r = s sqrt(2 (c - y)) of residual k (s = gamma^(k/2)).
  T Scale(int k) const { return static_cast<T>(std::pow(discount_, 0.5 * k)); }
  T Offset(int k) const { return static_cast<T>(k < horizon_ ? c_r_ : c_v_); }
  // Dual (primal + one tangent column per direction) pass for TangentBackward, then its reverse.
  void DualForward(const Vec& A, const Mat& V);
  void DualReverse(const Mat& Rbar, const Mat& Rdotbar, bool with_grad, Mat* Abar, Mat* z0bar);
  const nn::Sequential<T>& SelectedQ() const { return use_q1_ ? *nets_.q1 : *nets_.q2; }

  ReturnNetworks<T> nets_;
  int horizon_, nz_, na_;
  double discount_;
  ReturnResidualConfig config_;
  double reward_floor_ = 0.0, value_floor_ = 0.0;  // the offsets' floors (config or default)
  double c_r_ = 0.0, c_v_ = 0.0;
  Vec z0_;
  // Forward / Jacobian pass (one column).
  std::vector<Ws> dyn_ws_, rew_ws_;
  Ws pi_ws_, q_ws_[2];
  std::vector<Mat> z_, zdot_;
  Vec y_;  // R_0 .. R_{H-1}, V
  bool use_q1_ = true;
  Mat x_, xdot_, p_, xq_;
  // Dual pass (B columns).
  std::vector<Ws> dyn_dual_, rew_dual_;
  Ws pi_dual_, q_dual_;
  std::vector<Mat> zb_, zdb_;
  std::vector<Mat> ydot_;  // per residual: the network output's tangent (1 x B)
  Vec g_dyn_, g_rew_, g_q1_, g_q2_, g_pi_;
  Vec last_a_;
  bool forward_valid_ = false;
  uint64_t generation_ = 0;
};

extern template class ReturnResidual<float>;
extern template class ReturnResidual<double>;

}  // namespace difftop
