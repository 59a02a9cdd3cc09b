#include "rl/difftop_rl.h"

#include <algorithm>
#include <cmath>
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
typename PolicyGradientLoss<T>::Vector PolicyGradientLoss<T>::Rollout(const Vector& z0, int horizon) {
  const int L = model_->latent_dim(), A = model_->action_dim();
  roll_pi_ws_.resize(horizon);
  roll_dyn_ws_.resize(horizon);
  Vector init(horizon * A);
  Matrix z = z0, x(L + A, 1);
  for (int k = 0; k < horizon; ++k) {
    const Matrix& a = model_->pi().Forward(z, &roll_pi_ws_[k]);
    init.segment(k * A, A) = a.col(0);
    if (k + 1 == horizon) break;
    x.topRows(L) = z;
    x.bottomRows(A) = a;
    z = model_->dynamics().Forward(x, &roll_dyn_ws_[k]);
  }
  return init;
}

// a_k = pi(z_k), z_{k+1} = d([z_k; a_k]): from the last action back to z_0.
template <class T>
void PolicyGradientLoss<T>::RolloutBackward(const Vector& dL_dinit, Vector* grad, Vector* dz) {
  const int L = model_->latent_dim(), A = model_->action_dim();
  const int H = static_cast<int>(dL_dinit.size()) / A;
  roll_g_dyn_.setZero(model_->dynamics().num_parameters());
  roll_g_pi_.setZero(model_->pi().num_parameters());
  Matrix zbar = Matrix::Zero(L, 1), abar, xbar, pbar;
  for (int k = H - 1; k >= 0; --k) {
    abar = dL_dinit.segment(k * A, A);
    if (k + 1 < H) {  // zbar: the adjoint of z_{k+1} = d([z_k; a_k])
      model_->dynamics().Backward(zbar, &roll_dyn_ws_[k], &xbar, &roll_g_dyn_);
      zbar = xbar.topRows(L);
      abar += xbar.bottomRows(A);
    } else {
      zbar.setZero();
    }
    model_->pi().Backward(abar, &roll_pi_ws_[k], &pbar, &roll_g_pi_);
    zbar += pbar;
  }
  if (grad != nullptr) {
    grad->head(roll_g_dyn_.size()) += roll_g_dyn_;
    grad->tail(roll_g_pi_.size()) += roll_g_pi_;
  }
  *dz += zbar.col(0);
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
  // The q scale: the critic at pi's actions (the initializers' first actions), detached.
  double scale = 0.0;
  if (config_.pg_scale == PgScale::kQ) {
    Matrix a, q;
    model_->Policy(Z0, Matrix(), &a);
    model_->MinQ(Z0, a, /*target=*/false, &q);
    scale = q.cwiseAbs().sum() / N;
  }
  const T weight = static_cast<T>(coef / (N * std::max(1.0, scale)));
  double loss = 0.0;
  PgStats s;
  s.problems = N;
  const bool unrolled =
      config_.backward.mode == BackwardMode::kUnroll || config_.backward.mode == BackwardMode::kTruncated;
  Vector z, a_init, a_star, dL_dA, dz, dinit;
  for (int n = 0; n < N; ++n) {
    z = Z0.col(n);
    a_init = Rollout(z, horizon);
    const SolveSummary summary = e.optimizer->Solve(z, Vector(), a_init, &a_star);
    s.mean_iterations += summary.iterations;
    if (summary.numerical_failure) ++s.solver_failures;
    loss += OuterCritic(z, a_star, weight, &dL_dA);
    if (grad == nullptr && dZ0 == nullptr) continue;
    const BackwardSummary b = e.optimizer->Backward(dL_dA, grad, &dz, nullptr, unrolled ? &dinit : nullptr);
    if (!b.ok && !summary.numerical_failure) ++s.backward_failures;
    // The initializer's path (nonzero only when the unrolled backward reached the first step).
    if (unrolled && b.ok && dinit.size() > 0 && dinit.cwiseAbs().maxCoeff() > T(0))
      RolloutBackward(dinit, grad, &dz);
    if (dZ0 != nullptr) dZ0->col(n) = dz;
  }
  s.mean_iterations /= N;
  if (stats != nullptr) *stats = s;
  return loss;
}

template <class T>
void MaskPgGradient(const DifftopRlConfig& config, const TdmpcModel<T>& model, nn::Vector<T>* grad) {
  const std::pair<PgTarget, nn::Index> parts[] = {
      {PgTarget::kDynamics, model.dynamics().num_parameters()},
      {PgTarget::kReward, model.reward().num_parameters()},
      {PgTarget::kQ, model.q1().num_parameters() + model.q2().num_parameters()},
      {PgTarget::kPi, model.pi().num_parameters()}};
  nn::Index offset = 0;
  for (const auto& [part, size] : parts) {
    if (!config.PgInto(part)) grad->segment(offset, size).setZero();
    offset += size;
  }
}

template <class T>
double EpisodePgLoss(const DifftopRlConfig& config, TdmpcModel<T>* model, PolicyGradientLoss<T>* pg,
                     const ObsBatchT<T>& obs, int horizon, nn::Vector<T>* grad_model, nn::Vector<T>* grad_pi,
                     PgStats* stats) {
  const nn::Index enc = model->encoder_num_parameters(), pi_n = model->pi_parameters().size();
  if (grad_model->size() != model->model_parameters().size() || grad_pi->size() != pi_n)
    throw std::invalid_argument("EpisodePgLoss: the gradients must have the model's and pi's sizes");
  nn::Matrix<T> z, dz;
  model->Encode(obs, nn::ForwardContext{}, &z);
  nn::Vector<T> g = nn::Vector<T>::Zero(pg->num_parameters());
  const double loss = pg->Compute(z, horizon, config.pg_coef, &dz, &g, stats);
  MaskPgGradient(config, *model, &g);
  // g is [dynamics, reward, q1, q2, pi]; the model's layout puts the encoder first.
  grad_model->segment(enc, g.size() - pi_n) += g.head(g.size() - pi_n);
  *grad_pi += g.tail(pi_n);
  if (config.PgInto(PgTarget::kEncoder)) {
    nn::Vector<T> g_enc = nn::Vector<T>::Zero(enc);
    model->EncodeBackward(dz, &g_enc);
    grad_model->head(enc) += g_enc;
  }
  return loss;
}

template void MaskPgGradient(const DifftopRlConfig&, const TdmpcModel<float>&, nn::Vector<float>*);
template void MaskPgGradient(const DifftopRlConfig&, const TdmpcModel<double>&, nn::Vector<double>*);
template double EpisodePgLoss(const DifftopRlConfig&, TdmpcModel<float>*, PolicyGradientLoss<float>*,
                              const ObsBatchT<float>&, int, nn::Vector<float>*, nn::Vector<float>*, PgStats*);
template double EpisodePgLoss(const DifftopRlConfig&, TdmpcModel<double>*, PolicyGradientLoss<double>*,
                              const ObsBatchT<double>&, int, nn::Vector<double>*, nn::Vector<double>*,
                              PgStats*);

template class ReturnSolvers<float>;
template class ReturnSolvers<double>;
template class PolicyGradientLoss<float>;
template class PolicyGradientLoss<double>;

}  // namespace difftop
