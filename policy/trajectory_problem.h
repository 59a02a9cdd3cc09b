#pragma once
/// The trajectory-optimization problem inside DiffTOP (docs/method.md): the learned
/// latent model (dynamics d and cost f, or the released code's scalar chunk scorer G) and the stacked
/// residual vector R(A; theta, z0, c) over an action chunk A = (a_0 .. a_{H-1}).
///
/// Residual layout, form "vector" (the default, the paper's problem):
///   z_0 = h(o) (given), z_{k+1} = z_k + d([z_k; a_k])   (or d([z_k; a_k]) without residual_dynamics)
///   R[k*nr : (k+1)*nr]       = gamma^(k/2) f([z_k; a_k; c]),           k = 0 .. H-1
///   R[H*nr : (H+1)*nr]       = gamma^(H/2) f([z_H; 0; c])               if terminal_cost
///   then smoothness_weight * (a_k - a_{k-1}), k = 1 .. H-1               if smoothness_weight > 0
///   then magnitude_weight * (a_k - a_ref_k), k = 0 .. H-1                if magnitude_weight > 0
///   where a_ref = 0 (magnitude_reference: zero) or the solve's initial chunk (magnitude_reference:
///   init: a proximal term that anchors the optimum to the initializer, e.g. the base policy's chunk;
///   a_ref is a constant of every gradient)
/// so the objective 1/2 ||R||^2 = sum_k gamma^k 1/2 ||f(z_k, a_k, c)||^2 + ... Units: normalized actions
/// in [-1, 1]; latents and residuals are unitless.
///
/// Residual layout, form "scalar_chunk" (the released DiffTORI code's IL form): no dynamics;
///   R[0] = scalar_offset - G([z_0; vec(A); c])       (one residual; G is an MLP with one output)
///
/// Derivatives. Evaluate() computes R and the Jacobian J = dR/dA in forward mode, exploiting causality:
/// the dynamics at step k carry only the na * (k + 1) tangent columns of a_0 .. a_k (60 columns per
/// iteration for H = 5, na = 4). TangentBackward() is the reverse pass of (R, J V) for tangent directions
/// V: the gradient, w.r.t. A, the model parameters theta, z_0 and c, of
///   S = <Rbar, R(A)> + <Rdotbar, J(A) V>,
/// which is what the implicit-function and unrolled backward modes need (method.md): with Rbar = J v,
/// Rdotbar = R it is d/dtheta [R^T (J v)], the full mixed term including dJ/dtheta; with V = e_j it gives
/// column j of the exact Hessian.
///
/// Model / workspace split: LatentModel is the configuration and parameters (const while solving);
/// TrajectoryResidual holds the per-call workspaces (one per thread) and a const pointer to the model.

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "core/limits.h"
#include "core/nn/sequential.h"
#include "core/rng.h"
#include "core/yaml_io.h"
#include "policy/residual_problem.h"

namespace difftop {

/// The trajectory problem's residual form (the layouts above).
enum class CostForm { kVector, kScalarChunk };
DIFFTOP_ENUM_NAMES(CostForm, {CostForm::kVector, "vector"}, {CostForm::kScalarChunk, "scalar_chunk"})

/// What the magnitude residuals measure the actions against: zero, or the initial chunk A_init.
enum class MagnitudeReference { kZero, kInit };
DIFFTOP_ENUM_NAMES(MagnitudeReference, {MagnitudeReference::kZero, "zero"}, {MagnitudeReference::kInit, "init"})

struct LatentModelConfig {
  CostForm form = CostForm::kVector;
  int latent_dim = 32;          // nz (set from the encoder by the policy)
  int action_dim = 4;           // na (set from the task by the policy)
  int horizon = 5;              // H
  int cvae_dim = 0;             // nc; 0 disables the CVAE latent
  int residual_dim = 16;        // nr, residuals per step (vector form)
  nn::MlpConfig dynamics{{256, 256}, nn::Activation::kELU, false, nn::Activation::kIdentity, 0.0};
  bool residual_dynamics = true;
  nn::MlpConfig cost{{256, 256}, nn::Activation::kELU, false, nn::Activation::kIdentity, 0.0};
  /// Multiplies the initial weights and bias of the cost network's last layer: a small scale starts the
  /// learned cost nearly flat, so that (with the anchor, magnitude_reference: init) the first solves
  /// stay at the initializer's chunk and training refines it, as Residual's zero-initialized last layer.
  double cost_init_scale = 1.0;
  double gamma = 1.0;
  bool terminal_cost = true;
  double smoothness_weight = 0.0;
  double magnitude_weight = 0.0;
  MagnitudeReference magnitude_reference = MagnitudeReference::kZero;  // see the residual layout
  double scalar_offset = 1000.0;  // scalar_chunk form: R = offset - G

  template <class A>
  void Serialize(A* a) {
    a->Visit("form", &form);
    a->Visit("latent_dim", &latent_dim, Constraint::Range(1, limits::kMaxLayerWidth));
    a->Visit("action_dim", &action_dim, Constraint::Range(1, limits::kMaxLayerWidth));
    a->Visit("horizon", &horizon, Constraint::Range(1, 256));
    a->Visit("cvae_dim", &cvae_dim, Constraint::Range(0, limits::kMaxLayerWidth));
    a->Visit("residual_dim", &residual_dim, Constraint::Range(1, limits::kMaxLayerWidth));
    a->Visit("dynamics", &dynamics);
    a->Visit("residual_dynamics", &residual_dynamics);
    a->Visit("cost", &cost);
    a->Visit("cost_init_scale", &cost_init_scale, Constraint::Positive());
    a->Visit("gamma", &gamma, Constraint::Range(0.0, 1.0));
    a->Visit("terminal_cost", &terminal_cost);
    a->Visit("smoothness_weight", &smoothness_weight, Constraint::NonNegative());
    a->Visit("magnitude_weight", &magnitude_weight, Constraint::NonNegative());
    a->Visit("magnitude_reference", &magnitude_reference);
    a->Visit("scalar_offset", &scalar_offset);
  }
  int num_actions() const { return horizon * action_dim; }
  int num_residuals() const;
};

/// The networks of the trajectory problem and their parameters, one flat vector:
/// vector form: [dynamics parameters; cost parameters]; scalar_chunk form: [scorer parameters].
template <class T>
class LatentModel {
 public:
  LatentModel(const LatentModelConfig& config, Rng* rng);
  /// Builds from explicit networks (tests, benchmarks): vector form needs `dynamics` (nz + na -> nz) and
  /// `cost` (nz + na + nc -> nr); scalar_chunk form needs only `cost` as the scorer
  /// (nz + H * na + nc -> 1). Throws std::invalid_argument on a dimension mismatch.
  LatentModel(const LatentModelConfig& config, nn::Sequential<T> dynamics, nn::Sequential<T> cost);

  const LatentModelConfig& config() const { return config_; }
  bool vector_form() const { return config_.form == CostForm::kVector; }
  const nn::Sequential<T>& dynamics() const { return dynamics_; }
  const nn::Sequential<T>& cost() const { return cost_; }
  nn::Sequential<T>& mutable_dynamics() { return dynamics_; }
  nn::Sequential<T>& mutable_cost() { return cost_; }

  nn::Index num_parameters() const { return dynamics_.num_parameters() + cost_.num_parameters(); }
  /// Offsets of the two networks in the flat vector.
  nn::Index dynamics_offset() const { return 0; }
  nn::Index cost_offset() const { return dynamics_.num_parameters(); }
  nn::Vector<T> parameters() const;
  void set_parameters(const Eigen::Ref<const nn::Vector<T>>& theta);

  /// Number of multiply-adds of one column through each network (for FLOP counts).
  double dynamics_macs() const;
  double cost_macs() const;

 private:
  void Check() const;

  LatentModelConfig config_;
  nn::Sequential<T> dynamics_;  // empty in the scalar_chunk form
  nn::Sequential<T> cost_;      // the scorer G in the scalar_chunk form
};

/// R(A) and its derivatives for one problem instance (z_0, c): the ResidualProblem
/// (policy/residual_problem.h) of DiffTOP's imitation learning. Not thread-safe: one per thread.
template <class T>
class TrajectoryResidual final : public ResidualProblem<T> {
 public:
  explicit TrajectoryResidual(const LatentModel<T>* model);

  int num_actions() const override { return model_->config().num_actions(); }
  int num_residuals() const override { return model_->config().num_residuals(); }
  nn::Index num_parameters() const override { return model_->num_parameters(); }
  int context_dim() const override { return model_->config().latent_dim; }
  int cvae_dim() const override { return model_->config().cvae_dim; }
  const LatentModel<T>& model() const { return *model_; }

  /// Sets the problem instance: z0 (latent_dim), c (cvae_dim; empty when cvae_dim = 0).
  void SetContext(const nn::Vector<T>& z0, const nn::Vector<T>& c) override;
  const nn::Vector<T>& z0() const { return z0_; }
  const nn::Vector<T>& c() const { return c_; }
  /// The reference chunk a_ref of the magnitude residuals when magnitude_reference is "init"
  /// (num_actions values; TrajectoryOptimizer::Solve sets it to its initial actions).
  void SetAnchor(const nn::Vector<T>& a_ref) override;

  /// R (num_residuals) and, if J is not null, J = dR/dA (num_residuals x num_actions, column-major).
  /// A has num_actions values, a_k = A[k * na : (k + 1) * na]. Returns false (and leaves R, J
  /// unspecified) if anything is not finite.
  bool Evaluate(const nn::Vector<T>& A, nn::Vector<T>* R, nn::Matrix<T>* J) override;

  /// J at the point of the immediately preceding Evaluate (which may have skipped J): reuses that call's
  /// forward pass. Only valid if nothing (no other Evaluate, SetContext or parameter change) happened in
  /// between; returns false if J is not finite.
  bool JacobianAtLastPoint(nn::Matrix<T>* J) override;
  /// Counts Evaluate / SetContext calls (so a caller can tell whether the last point is still current).
  uint64_t generation() const override { return generation_; }

  /// For B directions V (num_actions x B) and adjoints Rbar, Rdotbar (num_residuals x B; an empty Rbar
  /// means zero), with S_b = <Rbar_b, R(A)> + <Rdotbar_b, J(A) V_b>: writes Abar (num_actions x B,
  /// column b = dS_b/dA), and, each if not null, z0bar (latent_dim x B), cbar (cvae_dim x B), and
  /// ACCUMULATES sum_b dS_b/dtheta into *grad (model().num_parameters()).
  void TangentBackward(const nn::Vector<T>& A, const nn::Matrix<T>& V, const nn::Matrix<T>& Rbar,
                       const nn::Matrix<T>& Rdotbar, nn::Matrix<T>* Abar, nn::Matrix<T>* z0bar,
                       nn::Matrix<T>* cbar, nn::Vector<T>* grad) override;

  /// Floating-point operations of the last Evaluate (for GFLOP/s figures): 2 * MACs of the network
  /// products, primal and tangent.
  double last_evaluate_flops() const override { return flops_; }

 private:
  using Ws = typename nn::Sequential<T>::Workspace;
  bool EvaluateVector(const nn::Vector<T>& A, nn::Vector<T>* R, nn::Matrix<T>* J);
  void ForwardVector(const nn::Vector<T>& A, nn::Vector<T>* R);
  void TangentVector(nn::Matrix<T>* J);
  bool EvaluateScalar(const nn::Vector<T>& A, nn::Vector<T>* R, nn::Matrix<T>* J);
  void LinearResiduals(const nn::Vector<T>& A, nn::Vector<T>* R, nn::Matrix<T>* J) const;
  int linear_offset() const;
  // The steps of TangentBackward (its contract above). *cb accumulates dS/dc; grad_dyn_ / grad_cost_
  // the networks' parameter gradients when `with_grad`.
  void CheckTangentBackwardArgs(const nn::Vector<T>& A, const nn::Matrix<T>& V, const nn::Matrix<T>& Rbar,
                                const nn::Matrix<T>& Rdotbar, const nn::Vector<T>* grad) const;
  void ScalarTangentBackward(const nn::Vector<T>& A, const nn::Matrix<T>& V, const nn::Matrix<T>& Rbar,
                             const nn::Matrix<T>& Rdotbar, bool with_grad, nn::Matrix<T>* Abar,
                             nn::Matrix<T>* z0bar, nn::Matrix<T>* cb);
  // Vector form: the forward pass with one tangent column per direction (primal replicated across the
  // B columns) into the dual workspaces, then its reverse pass.
  void VectorForwardTangent(const nn::Vector<T>& A, const nn::Matrix<T>& V);
  void VectorReverse(const nn::Matrix<T>& Rbar, const nn::Matrix<T>& Rdotbar, bool with_grad, nn::Matrix<T>* Abar,
                     nn::Matrix<T>* z0bar, nn::Matrix<T>* cb);
  // The linear residuals (smoothness, magnitude): R_lin = W A, so <Rbar_lin, W A> adds W^T Rbar_lin.
  void LinearResidualsBackward(const nn::Vector<T>& A, const nn::Matrix<T>& Rbar, nn::Matrix<T>* Abar) const;

  const LatentModel<T>* model_;
  nn::Vector<T> z0_, c_;
  nn::Vector<T> anchor_;  // a_ref for magnitude_reference "init"
  // Forward-mode workspaces: one per step (the tangent width differs per step).
  std::vector<Ws> dyn_ws_, cost_ws_;
  nn::PackedWeights<T> dyn_packed_, cost_packed_;  // the Linear weights, packed per parameter version
  std::vector<nn::Matrix<T>> z_;       // z_k, nz x 1
  std::vector<nn::Matrix<T>> zdot_;    // dz_k/dA[0 : na*k], nz x (na*k)
  nn::Matrix<T> cost_in_, dyn_in_;                // primal inputs (one column)
  std::vector<nn::Matrix<T>> cost_xd_, dyn_xd_;   // per-step tangent inputs (their width differs per step)
  nn::Matrix<T> xin_, xdot_;                      // scratch of the scalar form
  // Dual (second-order) workspaces.
  std::vector<Ws> dyn_dual_ws_, cost_dual_ws_;
  std::vector<nn::Matrix<T>> zb_, zdb_, zd_;  // per step: z (nz x B), zdot (nz x B), and their adjoints
  double flops_ = 0.0;
  nn::Vector<T> grad_dyn_, grad_cost_;
  nn::Vector<T> last_a_;
  bool forward_valid_ = false;
  uint64_t generation_ = 0;
};

extern template class LatentModel<float>;
extern template class LatentModel<double>;
extern template class TrajectoryResidual<float>;
extern template class TrajectoryResidual<double>;

}  // namespace difftop
