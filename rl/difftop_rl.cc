#include "rl/difftop_rl.h"

#include <algorithm>
#include <stdexcept>

namespace difftop {

template <class T>
typename ReturnSolvers<T>::Entry& ReturnSolvers<T>::At(int horizon, double discount) {
  if (horizon < 1) throw std::invalid_argument("ReturnSolvers: horizon must be >= 1");
  if (static_cast<int>(entries_.size()) <= horizon) {
    entries_.resize(horizon + 1);
    discounts_.resize(horizon + 1, -1.0);
  }
  Entry& e = entries_[horizon];
  if (!e.residual || discounts_[horizon] != discount) {
    e.optimizer.reset();
    e.residual = std::make_unique<ReturnResidual<T>>(nets_, horizon, discount, config_.residual);
    e.optimizer =
        std::make_unique<TrajectoryOptimizer<T>>(e.residual.get(), config_.solver, config_.backward);
    discounts_[horizon] = discount;
  }
  return e;
}

LmPlanner::LmPlanner(const DifftopRlConfig& config, const ReturnNetworks<float>& nets)
    : solvers_(config, nets) {
  CheckValid(config, "LmPlanner");
}

Eigen::VectorXf LmPlanner::Plan(PlanningModel* /*model*/, const Eigen::VectorXf& z0,
                                const PlanRequest& request, Rng* rng) {
  const ReturnNetworks<float>& nets = solvers_.networks();
  if (request.horizon < 1) throw std::invalid_argument("LmPlanner::Plan: horizon must be >= 1");
  if (z0.size() != nets.latent_dim)
    throw std::invalid_argument("LmPlanner::Plan: z0 does not match the model");
  ReturnSolvers<float>::Entry& e = solvers_.At(request.horizon, request.discount);
  e.residual->SetContext(z0, Eigen::VectorXf());
  a_init_ = e.residual->PolicyRollout();
  summary_ = e.optimizer->Solve(z0, Eigen::VectorXf(), a_init_, &a_star_);
  if (summary_.numerical_failure) ++failures_;
  const int A = nets.action_dim;
  Eigen::VectorXf a = a_star_.head(A);
  if (!request.eval) {
    for (int i = 0; i < A; ++i) a(i) += static_cast<float>(request.min_std * rng->Normal());
  }
  return a.cwiseMax(-1.0f).cwiseMin(1.0f);
}

template <class T>
PolicyGradientLoss<T>::PolicyGradientLoss(const DifftopRlConfig& config, TdmpcModel<T>* model)
    : config_(config), model_(model), solvers_(config, ReturnNetworksOf(*model)) {
  CheckValid(config_, "PolicyGradientLoss");
}

template <class T>
nn::Index PolicyGradientLoss<T>::num_parameters() const {
  return model_->dynamics().num_parameters() + model_->reward().num_parameters() +
         model_->q1().num_parameters() + model_->q2().num_parameters() + model_->pi().num_parameters();
}

template <class T>
double PolicyGradientLoss<T>::OuterCritic(const Vector& z, const Vector& a_star, T weight, Vector* dL_dA) {
  const int A = model_->action_dim();
  Matrix q, dq_da;
  model_->MinQActionGradient(Matrix(z), Matrix(a_star.head(A)), &q, &dq_da);
  dL_dA->setZero(a_star.size());
  dL_dA->head(A) = -weight * dq_da.col(0);
  return -static_cast<double>(weight) * static_cast<double>(q(0, 0));
}

template <class T>
double PolicyGradientLoss<T>::Compute(const Matrix& Z0, int horizon, double coef, Matrix* dZ0, Vector* grad,
                                      PgStats* stats) {
  const int N = static_cast<int>(Z0.cols()), L = model_->latent_dim();
  if (Z0.rows() != L || N < 1)
    throw std::invalid_argument("PolicyGradientLoss: Z0 must be latent_dim x N, N >= 1");
  if (grad != nullptr && grad->size() != num_parameters())
    throw std::invalid_argument("PolicyGradientLoss: grad must have num_parameters() entries");
  typename ReturnSolvers<T>::Entry& e = solvers_.At(horizon, model_->config().discount);
  if (dZ0 != nullptr) dZ0->setZero(L, N);
  const T weight = static_cast<T>(coef / N);
  double loss = 0.0;
  PgStats s;
  s.problems = N;
  Vector z, a_init, a_star, dL_dA, dz;
  for (int n = 0; n < N; ++n) {
    z = Z0.col(n);
    e.residual->SetContext(z, Vector());
    a_init = e.residual->PolicyRollout();
    const SolveSummary summary = e.optimizer->Solve(z, Vector(), a_init, &a_star);
    s.mean_iterations += summary.iterations;
    if (summary.numerical_failure) ++s.solver_failures;
    loss += OuterCritic(z, a_star, weight, &dL_dA);
    if (grad == nullptr && dZ0 == nullptr) continue;
    const BackwardSummary b = e.optimizer->Backward(dL_dA, grad, &dz, nullptr);
    if (!b.ok && !summary.numerical_failure) ++s.backward_failures;
    if (dZ0 != nullptr) dZ0->col(n) = dz;
  }
  s.mean_iterations /= N;
  if (stats != nullptr) *stats = s;
  return loss;
}

template class ReturnSolvers<float>;
template class ReturnSolvers<double>;
template class PolicyGradientLoss<float>;
template class PolicyGradientLoss<double>;

}  // namespace difftop
