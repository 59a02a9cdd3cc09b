#include "rl/tdmpc_agent.h"

#include <algorithm>
#include <cmath>

#include "core/errors.h"

namespace difftop {
namespace {

TdmpcModel<float> MakeModel(const TdmpcConfig& config, const std::string& obs_mode, const ObsDims& dims,
                            int action_dim, uint64_t seed) {
  Rng rng(seed);
  return TdmpcModel<float>(config, obs_mode, dims, action_dim, &rng);
}

nn::EmaConfig TargetEma(double tau) {
  nn::EmaConfig c;
  c.warmup = false;
  c.max_decay = 1.0 - tau;
  c.min_decay = 0.0;
  return c;
}

}  // namespace

double LinearSchedule::At(int64_t step) const {
  if (steps <= 0) return end;
  const double f = std::min(1.0, static_cast<double>(step) / static_cast<double>(steps));
  return start + (end - start) * f;
}

TdmpcAgent::TdmpcAgent(const TdmpcConfig& model, const MppiConfig& planner, const TdmpcTrainConfig& train,
                       const std::string& obs_mode, const ObsDims& dims, int action_dim, uint64_t seed)
    : model_(MakeModel(model, obs_mode, dims, action_dim, seed)),
      train_(train),
      dims_(dims),
      planner_(std::make_unique<Mppi>(planner)),
      model_adam_(model_.model_parameters().size(), train.optimizer),
      pi_adam_(model_.pi_parameters().size(), train.optimizer),
      target_ema_(model_.target_parameters(), TargetEma(train.tau)) {
  CheckValid(train_, "TdmpcAgent");
}

TdmpcAgent::TdmpcAgent(const TdmpcConfig& model, const MppiConfig& planner, const TdmpcTrainConfig& train,
                       const DifftopRlConfig& difftop, const std::string& obs_mode, const ObsDims& dims,
                       int action_dim, uint64_t seed)
    : TdmpcAgent(model, planner, train, obs_mode, dims, action_dim, seed) {
  CheckValid(difftop, "TdmpcAgent (difftop)");
  difftop_ = difftop;
  if (difftop.planner == RlPlannerKind::kLm) {
    auto lm = std::make_unique<LmPlanner>(difftop, ReturnNetworksOf(model_));
    lm_planner_ = lm.get();
    planner_ = std::move(lm);
  }
  if (difftop.pg_loss) pg_ = std::make_unique<PolicyGradientLoss<float>>(difftop, &model_);
  if (pg_ && difftop.schedule() == PgSchedule::kEpisode) {
    nn::AdamConfig c = train.optimizer;
    c.grad_clip_norm = difftop.pg_grad_clip_norm.value_or(100.0);
    pg_adam_.emplace(model_.model_parameters().size() + model_.pi_parameters().size(), c);
  }
}

std::vector<nn::ParameterTensor> TdmpcAgent::PgTensors() const {
  std::vector<nn::ParameterTensor> t = model_.model_tensors();
  for (nn::ParameterTensor p : model_.pi_tensors()) {
    p.offset += model_.model_parameters().size();
    t.push_back(std::move(p));
  }
  return t;
}

int TdmpcAgent::PlanHorizon(int64_t env_step) const {
  const int h = static_cast<int>(std::lround(train_.horizon_schedule.At(env_step)));
  return std::clamp(h, 1, model_.config().horizon);
}

Eigen::VectorXf TdmpcAgent::Act(const Observation& obs, int64_t env_step, bool first_step, bool eval,
                                Rng* rng) {
  obs_.Resize(dims_, 1, 1);
  SetObsFrame(obs, dims_, 0, 0, &obs_);
  Eigen::MatrixXf z;
  model_.Encode(obs_, nn::ForwardContext{}, &z);
  PlanRequest request;
  request.horizon = PlanHorizon(env_step);
  request.discount = model_.config().discount;
  request.min_std = train_.std_schedule.At(env_step);
  request.policy_noise_std = model_.config().min_std;  // the reference's pi(z, cfg.min_std)
  request.first_step = first_step;
  request.eval = eval;
  return planner_->Plan(this, z.col(0), request, rng);
}

void TdmpcAgent::Next(const Eigen::MatrixXf& Z, const Eigen::MatrixXf& A, Eigen::MatrixXf* Z_next,
                      Eigen::MatrixXf* R) {
  model_.Next(Z, A, Z_next, R);
}

void TdmpcAgent::Value(const Eigen::MatrixXf& Z, Rng* rng, Eigen::MatrixXf* V) {
  Eigen::MatrixXf a;
  model_.Policy(Z, model_.DrawNoise(static_cast<int>(Z.cols()), model_.config().min_std, rng), &a);
  model_.MinQ(Z, a, /*target=*/false, V);
}

void TdmpcAgent::Policy(const Eigen::MatrixXf& Z, double noise_std, Rng* rng, Eigen::MatrixXf* A) {
  const Eigen::MatrixXf noise =
      noise_std > 0 ? model_.DrawNoise(static_cast<int>(Z.cols()), noise_std, rng) : Eigen::MatrixXf();
  model_.Policy(Z, noise, A);
}

void TdmpcAgent::PgAdjoint(const Eigen::MatrixXf& z0, int64_t env_step, Eigen::MatrixXf* dz0,
                           RlUpdateInfo* info) {
  const int n = std::min<int>(difftop_->pg_batch_size, static_cast<int>(z0.cols()));
  pg_grad_.setZero(pg_->num_parameters());
  Eigen::MatrixXf dz;
  PgStats stats;
  info->pg_loss =
      pg_->Compute(z0.leftCols(n), PlanHorizon(env_step), difftop_->pg_coef, &dz, &pg_grad_, &stats);
  info->has_pg = true;
  info->pg_solver_failures = stats.solver_failures + stats.backward_failures;
  dz0->setZero(z0.rows(), z0.cols());
  if (difftop_->PgInto(PgTarget::kEncoder)) dz0->leftCols(n) = dz;
  MaskPgGradient(*difftop_, model_, &pg_grad_);
}

RlUpdateInfo TdmpcAgent::Update(ReplayBuffer* buffer, int64_t env_step, Rng* rng) {
  const int H = model_.config().horizon, B = train_.batch_size;
  buffer->Sample(B, H, rng, &batch_);
  TdmpcModel<float>::Targets targets;
  model_.ComputeTargets(batch_, rng, &targets);
  Eigen::VectorXf grad = Eigen::VectorXf::Zero(model_adam_.first_moment().size());
  std::vector<Eigen::MatrixXf> zs;
  RlUpdateInfo info;
  TdmpcModel<float>::Z0Adjoint pg_adjoint;
  const bool pg = pg_ && difftop_->schedule() == PgSchedule::kUpdate && difftop_->PgActive(env_step);
  if (pg) {
    pg_adjoint = [&](const Eigen::MatrixXf& z0, Eigen::MatrixXf* dz0) {
      PgAdjoint(z0, env_step, dz0, &info);
    };
  }
  const TdmpcLosses losses = model_.ModelLoss(batch_, targets, rng, &grad, &zs, pg_adjoint);
  if (buffer->prioritized()) buffer->UpdatePriorities(batch_.starts, losses.td_error);
  if (pg) {
    // The problem's [dynamics, reward, q1, q2] follow the encoder in the model's parameters.
    const Eigen::Index enc = model_.encoder_num_parameters(), pi_n = model_.pi_parameters().size();
    grad.segment(enc, pg_grad_.size() - pi_n) += pg_grad_.head(pg_grad_.size() - pi_n);
  }
  Eigen::VectorXf theta = model_.model_parameters();
  const nn::AdamStepInfo step = model_adam_.Step(grad, &theta);
  model_.set_model_parameters(theta);
  // The policy on the detached latents of the unroll, step t weighted by rho^t / B.
  const int L = model_.latent_dim();
  Eigen::MatrixXf Z(L, (H + 1) * B), weights(1, (H + 1) * B);
  double rho_t = 1.0;
  for (int t = 0; t <= H; ++t, rho_t *= model_.config().rho) {
    Z.middleCols(t * B, B) = zs[t];
    weights.middleCols(t * B, B).setConstant(static_cast<float>(rho_t / B));
  }
  Eigen::VectorXf pi_grad = Eigen::VectorXf::Zero(model_.pi_parameters().size());
  const double pi_loss =
      model_.PiLoss(Z, weights, model_.DrawNoise((H + 1) * B, model_.config().min_std, rng), &pi_grad);
  if (pg) pi_grad += pg_grad_.tail(pi_grad.size());
  Eigen::VectorXf pi_theta = model_.pi_parameters();
  pi_adam_.Step(pi_grad, &pi_theta);
  model_.set_pi_parameters(pi_theta);
  ++updates_;
  if (updates_ % train_.target_update_every == 0) {
    target_ema_.Update(model_.target_source_parameters());
    model_.set_target_parameters(target_ema_.weights());
  }
  info.model_loss = losses.total;
  info.consistency_loss = losses.consistency;
  info.reward_loss = losses.reward;
  info.value_loss = losses.value;
  info.pi_loss = pi_loss;
  info.grad_norm = step.grad_norm;
  return info;
}

bool TdmpcAgent::EndEpisode(const RlEpisode& episode, int64_t env_step, RlUpdateInfo* info) {
  // Not before the first update either: until the loop's pretraining the networks are their initialization.
  if (!pg_adam_ || !difftop_->PgActive(env_step) || updates_ == 0) return false;
  // The states the episode's actions were chosen at (its last frame has none).
  std::vector<int> windows(static_cast<std::size_t>(episode.length()));
  for (int t = 0; t < episode.length(); ++t) windows[static_cast<std::size_t>(t)] = t;
  SelectWindows(episode.obs, dims_, windows, &episode_obs_);
  const Eigen::Index n_model = model_.model_parameters().size(), n_pi = model_.pi_parameters().size();
  Eigen::VectorXf g_model = Eigen::VectorXf::Zero(n_model), g_pi = Eigen::VectorXf::Zero(n_pi);
  PgStats stats;
  *info = RlUpdateInfo{};
  info->pg_loss =
      EpisodePgLoss(*difftop_, &model_, pg_.get(), episode_obs_, PlanHorizon(env_step), &g_model, &g_pi, &stats);
  info->has_pg = true;
  info->pg_solver_failures = stats.solver_failures + stats.backward_failures;
  Eigen::VectorXf grad(n_model + n_pi), theta(n_model + n_pi);
  grad << g_model, g_pi;
  theta << model_.model_parameters(), model_.pi_parameters();
  info->grad_norm = pg_adam_->Step(grad, &theta).grad_norm;
  model_.set_model_parameters(theta.head(n_model));
  model_.set_pi_parameters(theta.tail(n_pi));
  return true;
}

void TdmpcAgent::Save(CheckpointWriter* w) const {
  w->SetMetadata("agent_kind", kind());
  w->SetMetadata("agent_updates", std::to_string(updates_));
  w->WriteParameters("model", model_.model_tensors(), model_.model_parameters());
  w->WriteParameters("pi", model_.pi_tensors(), model_.pi_parameters());
  w->WriteParameters("target", model_.target_tensors(), model_.target_parameters());
  w->WriteAdam("model", model_.model_tensors(), model_adam_);
  w->WriteAdam("pi", model_.pi_tensors(), pi_adam_);
  w->WriteEma("target", model_.target_tensors(), target_ema_);
  if (pg_adam_) w->WriteAdam("pg", PgTensors(), *pg_adam_);
}

void TdmpcAgent::Load(const CheckpointReader& r) {
  if (r.GetMetadata("agent_kind") != kind()) {
    throw DataError({r.path()}, "holds a '" + r.GetMetadata("agent_kind") + "' agent, not " + kind());
  }
  Eigen::VectorXf v;
  r.ReadParameters("model", model_.model_tensors(), &v);
  model_.set_model_parameters(v);
  r.ReadParameters("pi", model_.pi_tensors(), &v);
  model_.set_pi_parameters(v);
  r.ReadParameters("target", model_.target_tensors(), &v);
  model_.set_target_parameters(v);
  r.ReadAdam("model", model_.model_tensors(), &model_adam_);
  r.ReadAdam("pi", model_.pi_tensors(), &pi_adam_);
  r.ReadEma("target", model_.target_tensors(), &target_ema_);
  if (pg_adam_) r.ReadAdam("pg", PgTensors(), &*pg_adam_);
  updates_ = std::stoll(r.GetMetadata("agent_updates"));
}

}  // namespace difftop
