#pragma once
/// The DiffTOP optimization layer: Ceres Levenberg-Marquardt over the action chunk A in the box
/// [action_lower, action_upper]^(H*na), and the gradient of the solution A*(theta, z0, c) for a
/// downstream loss, by one of the backward modes of docs/method.md:
///
///   implicit_gn     implicit function theorem with H = J^T J (+ implicit_damping I) and the FULL mixed
///                   term: dL/dtheta = -d/dtheta [R(A*, theta)^T (J(A*, theta) v)], H v = dL/dA*
///                   (what Theseus' IMPLICIT mode computes);
///   implicit_exact  the same with the exact Hessian J^T J + sum_i R_i d2R_i/dA2 (H * na columns of
///                   forward-over-reverse products);
///   unroll          reverse mode through every accepted LM step of this solve (exact for the solve that
///                   ran, with the accept / reject decisions and the damping of each step held fixed);
///   truncated       the same through the last `truncated_steps` accepted steps only (the released
///                   DiffTORI code backpropagates through its last 5 steps).
/// In every mode, coordinates at an active bound get zero gradient (Amos et al. 2018): in the implicit
/// modes those at a bound with the gradient pointing out of the box are removed from the linear system;
/// in the unrolled modes the projection onto the box has zero derivative where it clamps.
///
/// Active set. Each LM step freezes the coordinates at a bound whose gradient points out of the box
/// (their Jacobian column is zeroed for the step), so the step is the LM step of the remaining ones:
/// projected LM with an active set, which converges to a KKT point instead of stalling.
///
/// Unrolled modes hold each step's damping and active set fixed (as Theseus does for its damping). With
/// adaptive_damping, Ceres' trust-region radius is itself a smooth function of theta (through the step
/// quality ratio), which the unrolled gradient does not differentiate. With adaptive_damping = false the
/// damping is constant and the unrolled gradient is the exact derivative of the solve (the tests check
/// it against finite differences).
///
/// The Ceres set-up is chosen so that each LM step is reproducible for the unrolled backward:
/// Levenberg damping mu I (min_lm_diagonal = max_lm_diagonal = 1, no Jacobi scaling: the step solves
/// (J^T J + mu I) delta = -J^T R with mu = 1 / trust-region radius), bounds handled by Ceres' projection
/// of x + delta onto the box (its projected line search is disabled), monotonic steps. With
/// step_size < 1 (the released code's 3e-5), each iteration is one Ceres LM iteration followed by
/// x <- x + step_size (x_LM - x).
///
///   TrajectoryOptimizer<float> opt(&model, SolverConfig{}, BackwardConfig{});
///   Eigen::VectorXf a_star;
///   SolveSummary s = opt.Solve(z0, c, a_init, &a_star);     // s.numerical_failure: a_star = a_init
///   opt.Backward(dL_da_star, &dL_dtheta, &dL_dz0, &dL_dc); // after Solve, same thread
///
/// Not thread-safe: one optimizer per thread (they may share one const LatentModel). The networks run
/// in T (float at run time, double in tests); Ceres works in double on the stacked residual.

#include <Eigen/Core>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "core/parallel.h"
#include "core/yaml_io.h"
#include "policy/trajectory_problem.h"

namespace difftop {

/// Ceres' dense linear solver for the LM steps.
enum class LinearSolver { kDenseNormalCholesky, kDenseQr };
DIFFTOP_ENUM_NAMES(LinearSolver, {LinearSolver::kDenseNormalCholesky, "dense_normal_cholesky"},
                   {LinearSolver::kDenseQr, "dense_qr"})

/// How the gradient goes through the solver (see the file comment).
enum class BackwardMode { kImplicitGn, kImplicitExact, kUnroll, kTruncated };
DIFFTOP_ENUM_NAMES(BackwardMode, {BackwardMode::kImplicitGn, "implicit_gn"},
                   {BackwardMode::kImplicitExact, "implicit_exact"}, {BackwardMode::kUnroll, "unroll"},
                   {BackwardMode::kTruncated, "truncated"})

struct SolverConfig {
  int max_iterations = 10;
  double damping = 0.01;         // initial LM damping mu (1 / Ceres' initial trust-region radius)
  bool adaptive_damping = true;  // false: every step uses mu = `damping` (Theseus' default); the solve
                                 // stops at the first step that fails Ceres' ratio test
  double step_size = 1.0;        // fraction of each LM step taken (the released code: 3e-5)
  double function_tolerance = 0.0;
  double gradient_tolerance = 0.0;
  double parameter_tolerance = 0.0;
  LinearSolver linear_solver = LinearSolver::kDenseNormalCholesky;
  double action_lower = -1.0;
  double action_upper = 1.0;

  template <class A>
  void Serialize(A* a) {
    a->Visit("max_iterations", &max_iterations, Constraint::Range(1, 100000));
    a->Visit("damping", &damping, Constraint::Positive());
    a->Visit("adaptive_damping", &adaptive_damping);
    a->Visit("step_size", &step_size, Constraint::Range(1e-12, 1.0));
    a->Visit("function_tolerance", &function_tolerance, Constraint::NonNegative());
    a->Visit("gradient_tolerance", &gradient_tolerance, Constraint::NonNegative());
    a->Visit("parameter_tolerance", &parameter_tolerance, Constraint::NonNegative());
    a->Visit("linear_solver", &linear_solver);
    a->Visit("action_lower", &action_lower);
    a->Visit("action_upper", &action_upper);
    a->Require(action_lower < action_upper, "need action_lower < action_upper");
  }
};

struct BackwardConfig {
  BackwardMode mode = BackwardMode::kImplicitGn;
  int truncated_steps = 5;
  double implicit_damping = 0.0;     // added to the implicit modes' Hessian
  template <class A>
  void Serialize(A* a) {
    a->Visit("mode", &mode);
    a->Visit("truncated_steps", &truncated_steps, Constraint::Positive());
    a->Visit("implicit_damping", &implicit_damping, Constraint::NonNegative());
  }
};

struct SolveSummary {
  int iterations = 0;        // LM iterations (rejected ones included; Ceres' iteration 0 excluded)
  int successful_steps = 0;  // accepted LM steps
  double initial_cost = 0.0, final_cost = 0.0;  // 1/2 ||R||^2
  std::string termination;   // Ceres' message
  bool numerical_failure = false;  // non-finite residual / failed solve: the result is the initial actions
  std::string failure;
  int active_bounds = 0;     // coordinates of A* at a bound
};

struct BackwardSummary {
  bool ok = true;        // false: a failed factorization or non-finite gradient; gradients are zero
  std::string failure;
  int steps = 0;         // LM steps backpropagated (unrolled modes)
  int active_bounds = 0;
};

template <class T>
class TrajectoryOptimizer {
 public:
  using Vec = nn::Vector<T>;
  using Mat = nn::Matrix<T>;

  /// DiffTOP's imitation-learning problem over `model` (a TrajectoryResidual owned by the optimizer).
  TrajectoryOptimizer(const LatentModel<T>* model, const SolverConfig& solver, const BackwardConfig& backward);
  /// Any residual problem (policy/residual_problem.h), not owned: it must outlive the optimizer and is used
  /// by it alone while it solves (e.g. rl/'s ReturnResidual, DiffTOP-RL's planning problem).
  TrajectoryOptimizer(ResidualProblem<T>* problem, const SolverConfig& solver, const BackwardConfig& backward);
  ~TrajectoryOptimizer();
  TrajectoryOptimizer(const TrajectoryOptimizer&) = delete;
  TrajectoryOptimizer& operator=(const TrajectoryOptimizer&) = delete;

  /// Solves from A_init (projected onto the box) for the instance (z0, c). On numerical failure
  /// *A_star is the projected A_init and summary.numerical_failure says why.
  SolveSummary Solve(const Vec& z0, const Vec& c, const Vec& A_init, Vec* A_star);

  /// Gradients of a loss L(A*) of the last Solve: given dL/dA*, ACCUMULATES dL/dtheta into *grad
  /// (problem().num_parameters()) and writes dL/dz0 and dL/dc (each may be null). dL/dA_init (unrolled
  /// modes only; zero otherwise) goes to *dL_dinit if not null.
  BackwardSummary Backward(const Vec& dL_dA, Vec* grad, Vec* dL_dz0, Vec* dL_dc, Vec* dL_dinit = nullptr);

  const SolverConfig& solver_config() const { return solver_; }
  const BackwardConfig& backward_config() const { return backward_; }
  /// The IL model (first constructor only; std::logic_error otherwise).
  const LatentModel<T>& model() const;
  const ResidualProblem<T>& problem() const { return *residual_; }
  /// FLOPs of the network products in the last Solve (primal and tangent passes).
  double last_solve_flops() const { return solve_flops_; }

  /// One accepted LM step of the last Solve: from x, with damping mu, fraction step_size; `free` marks
  /// the coordinates the step could move (0: at a bound with the gradient pointing out of the box).
  struct Step {
    Eigen::VectorXd x;
    Eigen::VectorXi free;
    double mu;
    double step_size;
  };
  const std::vector<Step>& steps() const { return steps_; }

 private:
  class CeresCost;
  bool RunCeres(Eigen::VectorXd* x, double radius, int iterations, SolveSummary* summary, double* final_radius);
  BackwardSummary BackwardImplicit(const Vec& dL_dA, Vec* grad, Vec* dL_dz0, Vec* dL_dc);
  BackwardSummary BackwardUnrolled(const Vec& dL_dA, int max_steps, Vec* grad, Vec* dL_dz0, Vec* dL_dc,
                                   Vec* dL_dinit);
  Eigen::VectorXd Clamp(const Eigen::VectorXd& x) const;

  const LatentModel<T>* model_ = nullptr;  // the IL model, or null for a problem given directly
  SolverConfig solver_;
  BackwardConfig backward_;
  std::unique_ptr<TrajectoryResidual<T>> owned_residual_;  // the IL problem (first constructor)
  ResidualProblem<T>* residual_;
  std::unique_ptr<CeresCost> cost_;
  std::vector<Step> steps_;
  Vec a_star_;
  Eigen::VectorXd x_star_;  // A* in double, as Ceres returned it
  Vec g_theta_;
  bool solved_ = false;
  bool failed_ = false;
  double solve_flops_ = 0.0;
};

/// Solves independent problems of a batch on several threads (one optimizer per running thread); the
/// results are identical to solving them one by one, in any order, with any number of threads.
///
/// Threads: num_threads = 0 runs on the process's compute threads (core/parallel.h: ParallelFor on its pool,
/// ComputeThreads() at each call, e.g. from --threads); n >= 1 runs on exactly n threads (1: the calling
/// thread; n = ComputeThreads(): the pool; any other n: n - 1 threads started for the call).
///
/// Work: the batch is split into tasks of kProblemsPerTask consecutive problems (a split that does not depend
/// on the threads); each task sums its problems' dL_b/dtheta, in problem order, into its own buffer, and
/// grad_sum adds the tasks' buffers in task order: the sum is bit-identical for any number of threads. The
/// task buffers and the optimizers are kept between calls; per-problem gradient vectors are made only when
/// `grads` asks for them. One call at a time per object.
template <class T>
class BatchTrajectoryOptimizer {
 public:
  using Vec = nn::Vector<T>;
  static constexpr int kProblemsPerTask = 2;
  BatchTrajectoryOptimizer(const LatentModel<T>* model, const SolverConfig& solver, const BackwardConfig& backward,
                           int num_threads = 0);
  /// The threads of the next call: num_threads, or ComputeThreads() when it is 0.
  int num_threads() const;
  /// Gradient of the loss for problem b at its solution: returns dL/dA* (may depend only on b and A*).
  using LossGradient = std::function<Vec(int b, const Vec& A_star)>;
  /// Solves problem b for (z0[b], c[b], A_init[b]) and, when loss_gradient is set, runs its Backward:
  /// grads[b] (zeroed here, then dL_b/dtheta), dz0[b], dc[b] and backward[b], each where not null, and
  /// *grad_sum = sum_b dL_b/dtheta (resized to model().num_parameters(); the reduction of the class
  /// comment). A failed backward contributes zero.
  void SolveAndBackward(const std::vector<Vec>& z0, const std::vector<Vec>& c, const std::vector<Vec>& A_init,
                        std::vector<Vec>* A_star, std::vector<SolveSummary>* summaries,
                        const LossGradient& loss_gradient = nullptr, std::vector<Vec>* grads = nullptr,
                        std::vector<Vec>* dz0 = nullptr, std::vector<Vec>* dc = nullptr,
                        std::vector<BackwardSummary>* backward = nullptr, Vec* grad_sum = nullptr);

 private:
  TrajectoryOptimizer<T>* Acquire();
  void Release(TrajectoryOptimizer<T>* opt);
  void RunTasks(int64_t num_tasks, int threads, TaskRef task);

  const LatentModel<T>* model_;
  SolverConfig solver_;
  BackwardConfig backward_;
  int num_threads_;
  std::vector<std::unique_ptr<TrajectoryOptimizer<T>>> optimizers_;  // one per running thread, made on demand
  std::mutex mu_;                                                      // guards optimizers_, free_
  std::vector<TrajectoryOptimizer<T>*> free_;                          // optimizers not in use
  std::vector<Vec> partial_;                                           // per task: its problems' gradient sum
};

extern template class TrajectoryOptimizer<float>;
extern template class TrajectoryOptimizer<double>;
extern template class BatchTrajectoryOptimizer<float>;
extern template class BatchTrajectoryOptimizer<double>;

}  // namespace difftop
