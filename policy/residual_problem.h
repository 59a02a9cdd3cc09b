#pragma once
/// The residual problem that TrajectoryOptimizer (policy/trajectory_optimizer.h) solves and
/// differentiates: a stacked residual R(A; theta, z0, c) over an action sequence A in a box, with its
/// Jacobian and the second-order reverse pass the backward modes need. Two implementations:
///   TrajectoryResidual (policy/trajectory_problem.h)  DiffTOP's imitation-learning problem (learned
///                                                      dynamics and cost, docs/method.md)
///   ReturnResidual (rl/return_residual.h)              DiffTOP-RL's problem: the negated return of
///                                                      TD-MPC's latent model as residuals (docs/rl.md)
///
/// The contract (the optimizer relies on every line of it):
/// - theta is the problem's flat parameter vector (num_parameters()), z0 its latent start (context_dim())
///   and c an optional conditioning vector (cvae_dim(), 0 when unused); all three are constants of A.
/// - SetContext(z0, c) sets the instance; SetAnchor(A_init) tells the problem the solve's initial actions
///   (a problem may use them, e.g. as the reference of a proximal term, but they are constants of every
///   gradient). Both advance generation().
/// - Evaluate(A, R, J) writes R (num_residuals()) and, if J is not null, J = dR/dA (num_residuals x
///   num_actions); false (R, J unspecified) when anything is not finite. It advances generation().
/// - JacobianAtLastPoint(J): J at the point of the immediately preceding Evaluate (same generation).
/// - TangentBackward(A, V, Rbar, Rdotbar, ...): for B directions V (num_actions x B) and adjoints Rbar
///   (empty: zero) and Rdotbar (num_residuals x B), with S_b = <Rbar_b, R(A)> + <Rdotbar_b, J(A) V_b>,
///   writes Abar (num_actions x B, dS_b/dA), z0bar (context_dim x B), cbar (cvae_dim x B), each if not
///   null, and ACCUMULATES sum_b dS_b/dtheta into *grad (if not null).
/// Not thread-safe: one instance per thread.

#include <cstdint>

#include "core/nn/sequential.h"

namespace difftop {

template <class T>
class ResidualProblem {
 public:
  virtual ~ResidualProblem() = default;
  virtual int num_actions() const = 0;
  virtual int num_residuals() const = 0;
  virtual nn::Index num_parameters() const = 0;
  virtual int context_dim() const = 0;
  virtual int cvae_dim() const = 0;

  virtual void SetContext(const nn::Vector<T>& z0, const nn::Vector<T>& c) = 0;
  virtual void SetAnchor(const nn::Vector<T>& A_init) = 0;
  virtual bool Evaluate(const nn::Vector<T>& A, nn::Vector<T>* R, nn::Matrix<T>* J) = 0;
  virtual bool JacobianAtLastPoint(nn::Matrix<T>* J) = 0;
  virtual uint64_t generation() const = 0;
  virtual void TangentBackward(const nn::Vector<T>& A, const nn::Matrix<T>& V, const nn::Matrix<T>& Rbar,
                               const nn::Matrix<T>& Rdotbar, nn::Matrix<T>* Abar, nn::Matrix<T>* z0bar,
                               nn::Matrix<T>* cbar, nn::Vector<T>* grad) = 0;
  /// Floating-point operations of the last Evaluate (0 if the problem does not count them).
  virtual double last_evaluate_flops() const { return 0.0; }
};

}  // namespace difftop
