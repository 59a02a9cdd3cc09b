#include "policy/trajectory_optimizer.h"

#include <ceres/ceres.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <thread>

namespace difftop {
namespace {

ceres::LinearSolverType CeresLinearSolver(LinearSolver solver) {
  switch (solver) {
    case LinearSolver::kDenseNormalCholesky:
      return ceres::DENSE_NORMAL_CHOLESKY;
    case LinearSolver::kDenseQr:
      return ceres::DENSE_QR;
  }
  throw std::invalid_argument("TrajectoryOptimizer: unknown linear solver");
}

}  // namespace

// The stacked residual as a Ceres cost function: one parameter block (A), analytic Jacobian from the
// networks' forward-mode pass. It records the points where Ceres asks for a Jacobian: Ceres does so at
// the initial point and after every accepted step, which is the trajectory the unrolled backward needs.
//
// Active bounds: a coordinate at a bound whose gradient (J^T R) points out of the box gets a zero
// Jacobian column, so that the LM step leaves it where it is and the step of the free coordinates is
// the LM step of the reduced problem (projected Levenberg-Marquardt with an active set). Without this,
// the unconstrained step of the free coordinates assumes that the clamped one moves, the projected step
// often increases the cost, and the solver stalls at a point that is not stationary in the free
// coordinates.
template <class T>
class TrajectoryOptimizer<T>::CeresCost final : public ceres::CostFunction {
 public:
  CeresCost(ResidualProblem<T>* residual, double lower, double upper)
      : residual_(residual), lower_(lower), upper_(upper) {
    set_num_residuals(residual->num_residuals());
    mutable_parameter_block_sizes()->push_back(residual->num_actions());
  }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const int nA = residual_->num_actions(), nR = residual_->num_residuals();
    const Eigen::Map<const Eigen::VectorXd> x(parameters[0], nA);
    const bool want_jacobian = jacobians != nullptr && jacobians[0] != nullptr;
    // Ceres asks for the Jacobian at an accepted candidate right after evaluating its residual: reuse
    // that forward pass.
    if (want_jacobian && forward_only_valid_ && forward_only_generation_ == residual_->generation() &&
        forward_only_point_ == x) {
      r_ = forward_only_r_;
      if (!residual_->JacobianAtLastPoint(&j_)) return false;
    } else {
      a_ = x.template cast<T>();
      if (!residual_->Evaluate(a_, &r_, want_jacobian ? &j_ : nullptr)) return false;
    }
    forward_only_valid_ = !want_jacobian;
    if (!want_jacobian) {
      forward_only_point_ = x;
      forward_only_r_ = r_;
      forward_only_generation_ = residual_->generation();
    }
    flops_ += residual_->last_evaluate_flops();
    Eigen::Map<Eigen::VectorXd>(residuals, nR) = r_.template cast<double>();
    if (want_jacobian) {
      // Keep the unmodified R and J of the last Jacobian point: the implicit backward needs them at A*.
      last_point_ = Eigen::Map<const Eigen::VectorXd>(parameters[0], nA);
      last_r_ = r_;
      last_j_ = j_;
      Eigen::VectorXi free = Eigen::VectorXi::Ones(nA);
      const Vec g = j_.transpose() * r_;
      for (int i = 0; i < nA; ++i) {
        const double a = parameters[0][i];
        if ((a <= lower_ && g[i] > 0) || (a >= upper_ && g[i] < 0)) {
          free[i] = 0;
          j_.col(i).setZero();
        }
      }
      free_masks_.push_back(free);
      // Ceres wants row-major nR x nA.
      Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(jacobians[0], nR, nA) =
          j_.template cast<double>();
      jacobian_points_.push_back(Eigen::Map<const Eigen::VectorXd>(parameters[0], nA));
    }
    return true;
  }

  std::vector<Eigen::VectorXd>& jacobian_points() const { return jacobian_points_; }
  std::vector<Eigen::VectorXi>& free_masks() const { return free_masks_; }
  /// Forgets the cached forward pass and the last Jacobian point (the context or the model changed).
  void Invalidate() const {
    forward_only_valid_ = false;
    last_point_.resize(0);
  }
  /// R at `x` through Evaluate's forward-only pass (remembered, so that Ceres' first Jacobian request at x
  /// reuses it); null if R is not finite.
  const Vec* ResidualAt(const Eigen::VectorXd& x) const {
    const double* parameters[] = {x.data()};
    residual_buffer_.resize(residual_->num_residuals());
    if (!Evaluate(parameters, residual_buffer_.data(), nullptr)) return nullptr;
    return &forward_only_r_;
  }
  /// R (finite) at `x` if that was the last Jacobian point, else null.
  const Vec* LastResidualAt(const Eigen::VectorXd& x) const {
    return last_point_.size() == x.size() && last_point_ == x ? &last_r_ : nullptr;
  }
  /// R and J (before the active-set masking) at `x` if that was the last Jacobian point.
  bool LastJacobianAt(const Eigen::VectorXd& x, Vec* R, Mat* J) const {
    if (last_point_.size() != x.size() || last_point_ != x) return false;
    *R = last_r_;
    *J = last_j_;
    return true;
  }
  double& flops() const { return flops_; }

 private:
  ResidualProblem<T>* residual_;
  double lower_, upper_;
  mutable std::vector<Eigen::VectorXi> free_masks_;
  mutable Eigen::VectorXd last_point_;
  mutable bool forward_only_valid_ = false;
  mutable uint64_t forward_only_generation_ = 0;
  mutable Eigen::VectorXd forward_only_point_;
  mutable Vec forward_only_r_;
  mutable Vec last_r_;
  mutable Mat last_j_;
  mutable Vec a_, r_;
  mutable Mat j_;
  mutable Eigen::VectorXd residual_buffer_;
  mutable std::vector<Eigen::VectorXd> jacobian_points_;
  mutable double flops_ = 0.0;
};

template <class T>
TrajectoryOptimizer<T>::TrajectoryOptimizer(const LatentModel<T>* model, const SolverConfig& solver,
                                            const BackwardConfig& backward)
    : model_(model),
      solver_(solver),
      backward_(backward),
      owned_residual_(std::make_unique<TrajectoryResidual<T>>(model)),
      residual_(owned_residual_.get()) {
  CheckValid(solver_, "TrajectoryOptimizer (solver)");
  CheckValid(backward_, "TrajectoryOptimizer (backward)");
  cost_ = std::make_unique<CeresCost>(residual_, solver.action_lower, solver.action_upper);
}

template <class T>
TrajectoryOptimizer<T>::TrajectoryOptimizer(ResidualProblem<T>* problem, const SolverConfig& solver,
                                            const BackwardConfig& backward)
    : solver_(solver), backward_(backward), residual_(problem) {
  if (problem == nullptr) throw std::invalid_argument("TrajectoryOptimizer: null residual problem");
  CheckValid(solver_, "TrajectoryOptimizer (solver)");
  CheckValid(backward_, "TrajectoryOptimizer (backward)");
  cost_ = std::make_unique<CeresCost>(residual_, solver.action_lower, solver.action_upper);
}

template <class T>
const LatentModel<T>& TrajectoryOptimizer<T>::model() const {
  if (model_ == nullptr) throw std::logic_error("TrajectoryOptimizer::model: built from a residual problem");
  return *model_;
}

template <class T>
TrajectoryOptimizer<T>::~TrajectoryOptimizer() = default;

template <class T>
Eigen::VectorXd TrajectoryOptimizer<T>::Clamp(const Eigen::VectorXd& x) const {
  return x.cwiseMax(solver_.action_lower).cwiseMin(solver_.action_upper);
}

template <class T>
bool TrajectoryOptimizer<T>::RunCeres(Eigen::VectorXd* x, double radius, int iterations, SolveSummary* summary,
                                      double* final_radius) {
  const int nA = residual_->num_actions();
  ceres::Problem::Options problem_options;
  problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.enable_fast_removal = false;
  ceres::Problem problem(problem_options);
  problem.AddResidualBlock(cost_.get(), nullptr, x->data());
  for (int i = 0; i < nA; ++i) {
    problem.SetParameterLowerBound(x->data(), i, solver_.action_lower);
    problem.SetParameterUpperBound(x->data(), i, solver_.action_upper);
  }
  ceres::Solver::Options options;
  options.minimizer_type = ceres::TRUST_REGION;
  options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  options.linear_solver_type = CeresLinearSolver(solver_.linear_solver);
  options.max_num_iterations = iterations;
  options.initial_trust_region_radius = radius;
  options.max_trust_region_radius = solver_.adaptive_damping ? 1e16 : 1.0 / solver_.damping;
  options.min_trust_region_radius = 1e-32;
  // Levenberg's damping mu I: the LM diagonal is clamped to exactly 1, and no Jacobi scaling.
  options.min_lm_diagonal = 1.0;
  options.max_lm_diagonal = 1.0;
  options.jacobi_scaling = false;
  // Bounds are enforced by projecting x + delta onto the box; no projected line search, so that every
  // step is x+ = clamp(x + delta) (what the unrolled backward differentiates).
  options.max_num_line_search_step_size_iterations = 0;
  options.use_nonmonotonic_steps = false;
  options.use_inner_iterations = false;
  options.function_tolerance = solver_.function_tolerance;
  options.gradient_tolerance = solver_.gradient_tolerance;
  options.parameter_tolerance = solver_.parameter_tolerance;
  options.num_threads = 1;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  std::string why;
  if (!options.IsValid(&why)) throw std::logic_error("TrajectoryOptimizer: invalid Ceres options: " + why);
  ceres::Solver::Summary s;
  ceres::Solve(options, &problem, &s);
  summary->termination = s.message;
  if (s.termination_type == ceres::FAILURE || !s.IsSolutionUsable() || !x->allFinite()) {
    summary->numerical_failure = true;
    summary->failure = "Ceres: " + s.message;
    return false;
  }
  // Reconstruct the accepted steps: Ceres evaluates the Jacobian at the initial point and after each
  // accepted step; the damping of the step taken at iteration i is 1 / (radius after iteration i - 1).
  const std::vector<Eigen::VectorXd>& points = cost_->jacobian_points();
  const std::vector<Eigen::VectorXi>& masks = cost_->free_masks();
  std::vector<Step> steps;
  for (std::size_t i = 1; i < s.iterations.size(); ++i) {
    if (!s.iterations[i].step_is_successful) continue;
    const std::size_t j = steps.size();
    if (j + 1 >= points.size()) break;
    steps.push_back({points[j], masks[j], 1.0 / s.iterations[i - 1].trust_region_radius, 1.0});
  }
  if (steps.size() + 1 != points.size()) {
    throw std::logic_error("TrajectoryOptimizer: Ceres evaluated " + std::to_string(points.size()) +
                           " Jacobians for " + std::to_string(steps.size()) + " accepted steps");
  }
  for (Step& st : steps) steps_.push_back(std::move(st));
  summary->iterations += static_cast<int>(s.iterations.size()) - 1;
  summary->successful_steps += static_cast<int>(steps.size());
  *final_radius = s.iterations.empty() ? radius : s.iterations.back().trust_region_radius;
  return true;
}

template <class T>
SolveSummary TrajectoryOptimizer<T>::Solve(const Vec& z0, const Vec& c, const Vec& A_init, Vec* A_star) {
  const int nA = residual_->num_actions();
  if (A_init.size() != nA) {
    throw std::invalid_argument("TrajectoryOptimizer::Solve: expected " + std::to_string(nA) +
                                " initial actions, got " + std::to_string(A_init.size()));
  }
  residual_->SetContext(z0, c);
  residual_->SetAnchor(A_init);
  cost_->Invalidate();
  steps_.clear();
  cost_->jacobian_points().clear();
  cost_->free_masks().clear();
  cost_->flops() = 0.0;
  SolveSummary summary;
  const Eigen::VectorXd x_init = Clamp(A_init.template cast<double>());
  Eigen::VectorXd x = x_init;
  const Vec* r_init = A_init.allFinite() ? cost_->ResidualAt(x_init) : nullptr;
  const bool init_ok = r_init != nullptr;
  summary.initial_cost = init_ok ? 0.5 * static_cast<double>(r_init->squaredNorm()) : 0.0;
  bool ok = init_ok;
  if (!init_ok) {
    summary.numerical_failure = true;
    summary.failure = "non-finite initial actions or residual at the initial actions";
  } else if (solver_.adaptive_damping && solver_.step_size >= 1.0) {
    double radius = 0.0;
    ok = RunCeres(&x, 1.0 / solver_.damping, solver_.max_iterations, &summary, &radius);
  } else {
    // Fixed damping and/or partial steps: one Ceres LM iteration at a time, then
    // x <- x + s (x_LM - x). With fixed damping every step uses mu = damping (Ceres would otherwise shrink
    // its radius after low-quality steps, as a smooth function of theta); a rejected step means no step
    // with this damping decreases the cost, and the next iterations would repeat it: stop.
    double radius = 1.0 / solver_.damping;
    for (int it = 0; it < solver_.max_iterations && ok; ++it) {
      Eigen::VectorXd x_lm = x;
      cost_->jacobian_points().clear();
      cost_->free_masks().clear();
      const std::size_t before = steps_.size();
      ok = RunCeres(&x_lm, radius, 1, &summary, &radius);
      if (!ok) break;
      if (steps_.size() == before) {
        if (!solver_.adaptive_damping) break;
      } else {
        steps_.back().step_size = solver_.step_size;
        x = x + solver_.step_size * (x_lm - x);
      }
      if (!solver_.adaptive_damping) radius = 1.0 / solver_.damping;
    }
  }
  // The residual at the solution: that of Ceres' last Jacobian point when x is that point (the last
  // accepted one), else a forward pass.
  Vec r;
  const Vec* r_final = ok ? cost_->LastResidualAt(x) : nullptr;
  if (ok && r_final == nullptr) {
    if (residual_->Evaluate(x.template cast<T>(), &r, nullptr)) {
      r_final = &r;
    } else {
      ok = false;
      summary.numerical_failure = true;
      summary.failure = "non-finite residual at the solution";
    }
  }
  if (!ok) {
    x = x_init;
    steps_.clear();
    summary.final_cost = summary.initial_cost;
  } else {
    summary.final_cost = 0.5 * static_cast<double>(r_final->squaredNorm());
  }
  for (int i = 0; i < nA; ++i) {
    summary.active_bounds += (x[i] <= solver_.action_lower || x[i] >= solver_.action_upper) ? 1 : 0;
  }
  solve_flops_ = cost_->flops();
  x_star_ = x;
  a_star_ = x.template cast<T>();
  *A_star = a_star_;
  solved_ = true;
  failed_ = !ok;
  return summary;
}

template <class T>
BackwardSummary TrajectoryOptimizer<T>::Backward(const Vec& dL_dA, Vec* grad, Vec* dL_dz0, Vec* dL_dc, Vec* dL_dinit) {
  if (!solved_) throw std::logic_error("TrajectoryOptimizer::Backward before Solve");
  const int nA = residual_->num_actions();
  if (dL_dA.size() != nA) {
    throw std::invalid_argument("TrajectoryOptimizer::Backward: expected dL/dA* of " + std::to_string(nA) +
                                " values, got " + std::to_string(dL_dA.size()));
  }
  // Gradients are built in members (no allocation) and added to the caller's only when finite.
  Vec& g_theta = g_theta_;
  g_theta.setZero(residual_->num_parameters());
  Vec g_z0 = Vec::Zero(residual_->context_dim()), g_c = Vec::Zero(residual_->cvae_dim());
  Vec g_init = Vec::Zero(nA);
  BackwardSummary b;
  if (failed_) {
    b.ok = false;
    b.failure = "the solve fell back to the initial actions: no gradient";
  } else {
    switch (backward_.mode) {
      case BackwardMode::kImplicitGn:
      case BackwardMode::kImplicitExact:
        b = BackwardImplicit(dL_dA, &g_theta, &g_z0, &g_c);
        break;
      case BackwardMode::kUnroll:
        b = BackwardUnrolled(dL_dA, static_cast<int>(steps_.size()), &g_theta, &g_z0, &g_c, &g_init);
        break;
      case BackwardMode::kTruncated:
        b = BackwardUnrolled(dL_dA, backward_.truncated_steps, &g_theta, &g_z0, &g_c, &g_init);
        break;
    }
    if (b.ok && !(nn::AllFinite(g_theta) && g_z0.allFinite() && g_c.allFinite() && g_init.allFinite())) {
      b.ok = false;
      b.failure = "non-finite gradient";
    }
    if (!b.ok) {
      g_theta.setZero();
      g_z0.setZero();
      g_c.setZero();
      g_init.setZero();
    }
  }
  if (grad != nullptr) *grad += g_theta;
  if (dL_dz0 != nullptr) *dL_dz0 = g_z0;
  if (dL_dc != nullptr) *dL_dc = g_c;
  if (dL_dinit != nullptr) *dL_dinit = g_init;
  return b;
}

template <class T>
BackwardSummary TrajectoryOptimizer<T>::BackwardImplicit(const Vec& dL_dA, Vec* grad, Vec* dL_dz0, Vec* dL_dc) {
  BackwardSummary b;
  const int nA = residual_->num_actions();
  Vec R;
  Mat J;
  if (!cost_->LastJacobianAt(x_star_, &R, &J)) residual_->Evaluate(a_star_, &R, &J);
  Mat H;
  if (backward_.mode == BackwardMode::kImplicitExact) {
    // Column j: grad_A [R^T (J e_j)] = (J^T J + sum_i R_i d2R_i/dA2) e_j.
    const Mat E = Mat::Identity(nA, nA);
    residual_->TangentBackward(a_star_, E, J, R.replicate(1, nA), &H, nullptr, nullptr, nullptr);
    H = (0.5 * (H + H.transpose())).eval();
  } else {
    H.noalias() = J.transpose() * J;
  }
  // Free coordinates: all but those at a bound with the gradient pointing out of the box (those are
  // locally constant: zero gradient).
  std::vector<int> free;
  const Vec g_A = J.transpose() * R;
  for (int i = 0; i < nA; ++i) {
    const double a = static_cast<double>(a_star_[i]);
    if ((a <= solver_.action_lower && g_A[i] > 0) || (a >= solver_.action_upper && g_A[i] < 0)) {
      ++b.active_bounds;
    } else {
      free.push_back(i);
    }
  }
  Vec v = Vec::Zero(nA);
  if (!free.empty()) {
    const int n = static_cast<int>(free.size());
    Eigen::MatrixXd Hf(n, n);
    Eigen::VectorXd gf(n);
    for (int i = 0; i < n; ++i) {
      gf[i] = static_cast<double>(dL_dA[free[i]]);
      for (int j = 0; j < n; ++j) Hf(i, j) = static_cast<double>(H(free[i], free[j]));
      Hf(i, i) += backward_.implicit_damping;
    }
    Eigen::LDLT<Eigen::MatrixXd> ldlt(Hf);
    Eigen::VectorXd vf = ldlt.info() == Eigen::Success ? Eigen::VectorXd(ldlt.solve(gf)) : Eigen::VectorXd();
    if (ldlt.info() != Eigen::Success || !vf.allFinite() || (Hf * vf - gf).norm() > 1e-6 * (1.0 + gf.norm())) {
      b.ok = false;
      b.failure = "implicit backward: the Hessian on the free coordinates is singular (add implicit_damping)";
      return b;
    }
    for (int i = 0; i < n; ++i) v[free[i]] = static_cast<T>(vf[i]);
  }
  // dL/d(theta, z0, c) = -d/d(.) [R^T (J v)] with A* and v fixed: the reverse pass with negated
  // adjoints accumulates the minus sign directly.
  const Mat Rbar = -(J * v);
  const Mat Rdotbar = -R;
  Mat Abar, z0bar, cbar;
  residual_->TangentBackward(a_star_, v, Rbar, Rdotbar, &Abar, &z0bar, &cbar, grad);
  *dL_dz0 = z0bar.col(0);
  *dL_dc = cbar.col(0);
  return b;
}

template <class T>
BackwardSummary TrajectoryOptimizer<T>::BackwardUnrolled(const Vec& dL_dA, int max_steps, Vec* grad, Vec* dL_dz0,
                                                         Vec* dL_dc, Vec* dL_dinit) {
  BackwardSummary b;
  const int nA = residual_->num_actions(), nR = residual_->num_residuals();
  Vec xbar = dL_dA;
  Vec R;
  Mat J, Abar, z0bar, cbar;
  Mat V(nA, 2), Rbar(nR, 2), Rdotbar(nR, 2);
  const int first = std::max(0, static_cast<int>(steps_.size()) - max_steps);
  for (int j = static_cast<int>(steps_.size()) - 1; j >= first; --j) {
    const Step& st = steps_[j];
    const Vec x = st.x.template cast<T>();
    residual_->Evaluate(x, &R, &J);
    // With P = diag(free): delta = -(P J^T J P + mu I)^{-1} P J^T R, u = x + delta,
    // x+ = (1 - s) x + s clamp(u). The active set is held fixed (it is piecewise constant).
    Mat Jf = J;
    for (int i = 0; i < nA; ++i) {
      if (st.free[i] == 0) Jf.col(i).setZero();
    }
    Eigen::MatrixXd M = (Jf.transpose() * Jf).template cast<double>();
    M.diagonal().array() += st.mu;
    Eigen::LLT<Eigen::MatrixXd> llt(M);
    if (llt.info() != Eigen::Success) {
      b.ok = false;
      b.failure = "unrolled backward: failed Cholesky of J^T J + mu I at step " + std::to_string(j);
      return b;
    }
    const Eigen::VectorXd delta = -llt.solve((Jf.transpose() * R).template cast<double>());
    const Eigen::VectorXd u = st.x + delta;
    Eigen::VectorXd ubar(nA);
    for (int i = 0; i < nA; ++i) {
      const bool clamped = u[i] <= solver_.action_lower || u[i] >= solver_.action_upper;
      ubar[i] = clamped ? 0.0 : st.step_size * static_cast<double>(xbar[i]);
    }
    // Identity paths: (1 - s) x and, through u = x + delta, s * mask.
    Vec xbar_prev = static_cast<T>(1.0 - st.step_size) * xbar + ubar.template cast<T>();
    // Through delta: with w = P M^{-1} ubar, p = J delta + R, q = J w, the adjoint contribution is
    // -[p^T dJ w + q^T dJ delta + q^T dR].
    Eigen::VectorXd w = llt.solve(ubar);
    for (int i = 0; i < nA; ++i) {
      if (st.free[i] == 0) w[i] = 0.0;
    }
    const Vec wT = w.template cast<T>(), dT = delta.template cast<T>();
    const Vec p = J * dT + R, q = J * wT;
    V.col(0) = wT;
    V.col(1) = dT;
    Rbar.col(0).setZero();
    Rbar.col(1) = -q;
    Rdotbar.col(0) = -p;
    Rdotbar.col(1) = -q;
    residual_->TangentBackward(x, V, Rbar, Rdotbar, &Abar, &z0bar, &cbar, grad);
    xbar_prev += Abar.col(0) + Abar.col(1);
    *dL_dz0 += z0bar.rowwise().sum();
    if (residual_->cvae_dim() > 0) *dL_dc += cbar.rowwise().sum();
    xbar = xbar_prev;
    ++b.steps;
  }
  // Gradient w.r.t. the initial actions (through the initial projection onto the box).
  if (first == 0 && dL_dinit != nullptr) {
    *dL_dinit = xbar;
  }
  return b;
}

// ---------------------------------------------------------------------------------------------------------

template <class T>
BatchTrajectoryOptimizer<T>::BatchTrajectoryOptimizer(const LatentModel<T>* model, const SolverConfig& solver,
                                                      const BackwardConfig& backward, int num_threads)
    : model_(model), solver_(solver), backward_(backward), num_threads_(num_threads) {
  if (num_threads < 0 || num_threads > 64) {
    throw std::invalid_argument("BatchTrajectoryOptimizer: num_threads must be in [0, 64] (0: ComputeThreads()), got " +
                                std::to_string(num_threads));
  }
  // The first optimizer checks the configs now rather than on the first call.
  optimizers_.push_back(std::make_unique<TrajectoryOptimizer<T>>(model, solver, backward));
  free_.push_back(optimizers_.back().get());
}

template <class T>
int BatchTrajectoryOptimizer<T>::num_threads() const {
  return num_threads_ > 0 ? num_threads_ : ComputeThreads();
}

template <class T>
TrajectoryOptimizer<T>* BatchTrajectoryOptimizer<T>::Acquire() {
  std::lock_guard<std::mutex> lock(mu_);
  if (free_.empty()) {
    optimizers_.push_back(std::make_unique<TrajectoryOptimizer<T>>(model_, solver_, backward_));
    return optimizers_.back().get();
  }
  TrajectoryOptimizer<T>* opt = free_.back();
  free_.pop_back();
  return opt;
}

template <class T>
void BatchTrajectoryOptimizer<T>::Release(TrajectoryOptimizer<T>* opt) {
  std::lock_guard<std::mutex> lock(mu_);
  free_.push_back(opt);
}

// Runs task(t), t < num_tasks, on `threads` threads: the calling thread alone, the process's pool, or threads
// started for this call (an explicit thread count other than the pool's).
template <class T>
void BatchTrajectoryOptimizer<T>::RunTasks(int64_t num_tasks, int threads, TaskRef task) {
  if (threads <= 1 || num_tasks <= 1) {
    for (int64_t t = 0; t < num_tasks; ++t) task(t);
    return;
  }
  if (threads == ComputeThreads()) {
    ParallelFor(num_tasks, task);
    return;
  }
  std::atomic<int64_t> next{0};
  std::mutex error_mu;
  std::exception_ptr error;
  auto work = [&] {
    for (int64_t t = next++; t < num_tasks; t = next++) {
      try {
        task(t);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mu);
        if (!error) error = std::current_exception();
      }
    }
  };
  std::vector<std::thread> started;
  for (int64_t i = 1; i < std::min<int64_t>(threads, num_tasks); ++i) started.emplace_back(work);
  work();
  for (std::thread& t : started) t.join();
  if (error) std::rethrow_exception(error);
}

template <class T>
void BatchTrajectoryOptimizer<T>::SolveAndBackward(const std::vector<Vec>& z0, const std::vector<Vec>& c,
                                                   const std::vector<Vec>& A_init, std::vector<Vec>* A_star,
                                                   std::vector<SolveSummary>* summaries,
                                                   const LossGradient& loss_gradient, std::vector<Vec>* grads,
                                                   std::vector<Vec>* dz0, std::vector<Vec>* dc,
                                                   std::vector<BackwardSummary>* backward, Vec* grad_sum) {
  const int B = static_cast<int>(z0.size());
  if (static_cast<int>(c.size()) != B || static_cast<int>(A_init.size()) != B) {
    throw std::invalid_argument("BatchTrajectoryOptimizer: z0, c and A_init must have the same length");
  }
  A_star->resize(B);
  summaries->resize(B);
  const bool with_backward = static_cast<bool>(loss_gradient);
  const bool with_sum = with_backward && grad_sum != nullptr;
  const Eigen::Index np = model_->num_parameters();
  if (with_backward) {
    if (grads) grads->assign(B, Vec::Zero(np));
    if (dz0) dz0->resize(B);
    if (dc) dc->resize(B);
    if (backward) backward->assign(B, BackwardSummary());
  }
  const int64_t num_tasks = NumChunks(B, kProblemsPerTask);
  if (with_sum && static_cast<int64_t>(partial_.size()) < num_tasks) partial_.resize(num_tasks);
  // Each problem is solved entirely by one optimizer; which one does not affect the result.
  auto task = [&](int64_t t) {
    TrajectoryOptimizer<T>* opt = Acquire();
    struct Releaser {
      BatchTrajectoryOptimizer* self;
      TrajectoryOptimizer<T>* opt;
      ~Releaser() { self->Release(opt); }
    } releaser{this, opt};
    Vec* part = with_sum ? &partial_[t] : nullptr;
    if (part) part->setZero(np);
    for (int64_t i = ChunkBegin(t, kProblemsPerTask); i < ChunkEnd(t, B, kProblemsPerTask); ++i) {
      const int b = static_cast<int>(i);
      (*summaries)[b] = opt->Solve(z0[b], c[b], A_init[b], &(*A_star)[b]);
      if (!with_backward) continue;
      // Backward accumulates: straight into the task's sum unless the caller wants the problem's own.
      Vec* g = grads ? &(*grads)[b] : part;
      const BackwardSummary bs = opt->Backward(loss_gradient(b, (*A_star)[b]), g, dz0 ? &(*dz0)[b] : nullptr,
                                               dc ? &(*dc)[b] : nullptr);
      if (grads && part) *part += (*grads)[b];
      if (backward) (*backward)[b] = bs;
    }
  };
  const int threads = num_threads();
  RunTasks(num_tasks, threads, task);
  if (!with_sum) return;
  // The tasks' sums in task order, element-wise (segments of the vector in parallel: the same order).
  grad_sum->resize(np);
  constexpr Eigen::Index kSegment = 16384;
  RunTasks(NumChunks(np, kSegment), threads, [&](int64_t s) {
    const Eigen::Index begin = ChunkBegin(s, kSegment), size = ChunkEnd(s, np, kSegment) - begin;
    auto out = grad_sum->segment(begin, size);
    out.setZero();
    for (int64_t t = 0; t < num_tasks; ++t) out += partial_[t].segment(begin, size);
  });
}

template class TrajectoryOptimizer<float>;
template class TrajectoryOptimizer<double>;
template class BatchTrajectoryOptimizer<float>;
template class BatchTrajectoryOptimizer<double>;

}  // namespace difftop
