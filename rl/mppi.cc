#include "rl/mppi.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace difftop {

Eigen::RowVectorXf EstimateValue(PlanningModel* model, const Eigen::MatrixXf& Z0,
                                 const std::vector<Eigen::MatrixXf>& actions, double discount, Rng* rng) {
  Eigen::MatrixXf z = Z0, z_next, r, v;
  Eigen::RowVectorXf G = Eigen::RowVectorXf::Zero(Z0.cols());
  double scale = 1.0;
  for (const Eigen::MatrixXf& a : actions) {
    model->Next(z, a, &z_next, &r);
    G += static_cast<float>(scale) * r.row(0);
    scale *= discount;
    z.swap(z_next);
  }
  model->Value(z, rng, &v);
  G += static_cast<float>(scale) * v.row(0);
  for (Eigen::Index i = 0; i < G.size(); ++i) {
    if (!std::isfinite(G(i))) G(i) = 0.0f;
  }
  return G;
}

Mppi::Mppi(const MppiConfig& config) : config_(config) { CheckValid(config_, "Mppi"); }

void Mppi::InitialMean(int horizon, int action_dim, bool first_step) {
  Eigen::MatrixXf mean = Eigen::MatrixXf::Zero(action_dim, horizon);
  // Warm start: the previous plan shifted by one step (the last step starts at 0).
  if (!first_step && mean_.rows() == action_dim && mean_.cols() > 1) {
    const int n = std::min<int>(horizon - 1, static_cast<int>(mean_.cols()) - 1);
    if (n > 0) mean.leftCols(n) = mean_.middleCols(1, n);
  }
  mean_ = std::move(mean);
}

void Mppi::PolicyTrajectories(PlanningModel* model, const Eigen::VectorXf& z0, const PlanRequest& request,
                              Rng* rng) {
  const int num_pi = static_cast<int>(config_.mixture_coef * config_.num_samples);
  pi_actions_.assign(request.horizon, Eigen::MatrixXf(model->action_dim(), num_pi));
  if (num_pi == 0) return;
  Eigen::MatrixXf z = z0.replicate(1, num_pi), z_next, r;
  for (int t = 0; t < request.horizon; ++t) {
    model->Policy(z, request.policy_noise_std, rng, &pi_actions_[t]);
    model->Next(z, pi_actions_[t], &z_next, &r);
    z.swap(z_next);
  }
}

void Mppi::SampleActions(const Eigen::MatrixXf& std, Rng* rng) {
  const int H = static_cast<int>(mean_.cols());
  const int A = static_cast<int>(mean_.rows());
  const int N = config_.num_samples;
  const int num_pi = pi_actions_.empty() ? 0 : static_cast<int>(pi_actions_[0].cols());
  actions_.resize(H);
  for (int t = 0; t < H; ++t) {
    actions_[t].resize(A, N + num_pi);
    for (int n = 0; n < N; ++n) {
      for (int i = 0; i < A; ++i) {
        const double a = mean_(i, t) + std(i, t) * rng->Normal();
        actions_[t](i, n) = static_cast<float>(std::clamp(a, -1.0, 1.0));
      }
    }
    if (num_pi > 0) actions_[t].rightCols(num_pi) = pi_actions_[t];
  }
}

Eigen::VectorXf Mppi::FitElites(const Eigen::RowVectorXf& value, const PlanRequest& request,
                                Eigen::MatrixXf* std) {
  const int total = static_cast<int>(value.size());
  const int K = std::min(config_.num_elites, total);
  std::vector<int> order(total);
  std::iota(order.begin(), order.end(), 0);
  std::partial_sort(order.begin(), order.begin() + K, order.end(),
                    [&](int a, int b) { return value(a) > value(b) || (value(a) == value(b) && a < b); });
  elites_.assign(order.begin(), order.begin() + K);
  const double max_value = value(elites_[0]);
  Eigen::VectorXf w(K);
  for (int k = 0; k < K; ++k)
    w(k) = static_cast<float>(std::exp(config_.temperature * (value(elites_[k]) - max_value)));
  w /= w.sum();
  const int H = static_cast<int>(mean_.cols());
  const int A = static_cast<int>(mean_.rows());
  Eigen::MatrixXf fit_mean = Eigen::MatrixXf::Zero(A, H), fit_var = Eigen::MatrixXf::Zero(A, H);
  for (int t = 0; t < H; ++t) {
    for (int k = 0; k < K; ++k) fit_mean.col(t) += w(k) * actions_[t].col(elites_[k]);
    for (int k = 0; k < K; ++k)
      fit_var.col(t) += w(k) * (actions_[t].col(elites_[k]) - fit_mean.col(t)).array().square().matrix();
  }
  *std = fit_var.array()
             .sqrt()
             .cwiseMax(static_cast<float>(request.min_std))
             .cwiseMin(static_cast<float>(config_.max_std));
  mean_ =
      static_cast<float>(config_.momentum) * mean_ + static_cast<float>(1.0 - config_.momentum) * fit_mean;
  return w;
}

Eigen::VectorXf Mppi::Plan(PlanningModel* model, const Eigen::VectorXf& z0, const PlanRequest& request,
                           Rng* rng) {
  if (request.horizon < 1) throw std::invalid_argument("Mppi::Plan: horizon must be >= 1");
  if (z0.size() != model->latent_dim())
    throw std::invalid_argument("Mppi::Plan: z0 does not match the model");
  const int A = model->action_dim();
  InitialMean(request.horizon, A, request.first_step);
  PolicyTrajectories(model, z0, request, rng);
  Eigen::MatrixXf std = Eigen::MatrixXf::Constant(A, request.horizon, static_cast<float>(config_.max_std));
  const int columns = config_.num_samples + static_cast<int>(pi_actions_[0].cols());
  const Eigen::MatrixXf Z0 = z0.replicate(1, columns);
  Eigen::VectorXf w;
  for (int it = 0; it < config_.iterations; ++it) {
    SampleActions(std, rng);
    const Eigen::RowVectorXf value = EstimateValue(model, Z0, actions_, request.discount, rng);
    w = FitElites(value, request, &std);
  }
  // One elite, drawn by its weight; its first action (plus exploration noise when training).
  double u = rng->Uniform(), acc = 0.0;
  int chosen = static_cast<int>(w.size()) - 1;
  for (int k = 0; k < w.size(); ++k) {
    acc += w(k);
    if (u < acc) {
      chosen = k;
      break;
    }
  }
  Eigen::VectorXf a = actions_[0].col(elites_[chosen]);
  if (!request.eval) {
    for (int i = 0; i < A; ++i) a(i) += static_cast<float>(std(i, 0) * rng->Normal());
  }
  return a.cwiseMax(-1.0f).cwiseMin(1.0f);
}

}  // namespace difftop
