#include "rl/tdmpc_model.h"

#include <cmath>
#include <stdexcept>

namespace difftop {
namespace {

template <class T>
nn::Sequential<T> MakeCritic(int in, int mlp, Rng* rng) {
  using nn::Activation;
  nn::Sequential<T> q;
  q.Add(std::make_unique<nn::Linear<T>>(
            in, mlp, nn::InitSpec{nn::InitScheme::kKaimingUniform, nn::InitGain(Activation::kTanh)}),
        rng);
  q.Add(std::make_unique<nn::LayerNorm<T>>(mlp), rng);
  q.Add(std::make_unique<nn::ActivationLayer<T>>(Activation::kTanh, mlp), rng);
  q.Add(std::make_unique<nn::Linear<T>>(
            mlp, mlp, nn::InitSpec{nn::InitScheme::kKaimingUniform, nn::InitGain(Activation::kELU)}),
        rng);
  q.Add(std::make_unique<nn::ActivationLayer<T>>(Activation::kELU, mlp), rng);
  q.Add(std::make_unique<nn::Linear<T>>(mlp, 1, nn::InitSpec{nn::InitScheme::kZero, 1.0}), rng);
  return q;
}

// Appends `v` at `*offset` of `out` and advances the offset.
template <class T>
void Put(const nn::Vector<T>& v, nn::Vector<T>* out, nn::Index* offset) {
  out->segment(*offset, v.size()) = v;
  *offset += v.size();
}

template <class T>
nn::Vector<T> Take(const nn::Vector<T>& from, nn::Index n, nn::Index* offset) {
  nn::Vector<T> v = from.segment(*offset, n);
  *offset += n;
  return v;
}

template <class T>
void AddTensors(const std::string& name, const std::vector<nn::ParameterTensor>& tensors, nn::Index size,
                std::vector<nn::ParameterTensor>* out, nn::Index* offset) {
  for (nn::ParameterTensor& t : nn::PrefixedTensors(name, tensors, *offset)) out->push_back(std::move(t));
  *offset += size;
}

}  // namespace

template <class T>
TdmpcModel<T>::TdmpcModel(const TdmpcConfig& config, const std::string& obs_mode, const ObsDims& dims,
                          int action_dim, Rng* rng)
    : config_(config), obs_mode_(obs_mode), dims_(dims), action_dim_(action_dim) {
  CheckValid(config_, "TdmpcModel");
  if (action_dim < 1) throw std::invalid_argument("TdmpcModel: action_dim must be >= 1");
  if (obs_mode != "state" && obs_mode != "rgb") {
    throw std::invalid_argument("TdmpcModel: observation mode '" + obs_mode + "' (expected state or rgb)");
  }
  encoder_ = MakeEncoder<T>(config_.encoder, obs_mode, dims, /*n_obs=*/1, rng);
  latent_dim_ = encoder_->latent_dim();
  BuildHeads(rng);
  target_encoder_ = encoder_->Clone();
  target_q1_ = q1_;
  target_q2_ = q2_;
}

template <class T>
TdmpcModel<T>::TdmpcModel(const TdmpcModel& o)
    : config_(o.config_),
      obs_mode_(o.obs_mode_),
      dims_(o.dims_),
      action_dim_(o.action_dim_),
      latent_dim_(o.latent_dim_),
      encoder_(o.encoder_->Clone()),
      target_encoder_(o.target_encoder_->Clone()),
      dynamics_(o.dynamics_),
      reward_(o.reward_),
      q1_(o.q1_),
      q2_(o.q2_),
      pi_(o.pi_),
      target_q1_(o.target_q1_),
      target_q2_(o.target_q2_) {}

template <class T>
void TdmpcModel<T>::BuildHeads(Rng* rng) {
  using nn::Activation;
  const int L = latent_dim_, A = action_dim_, M = config_.mlp_dim;
  dynamics_ = nn::MakeMlp<T>({L + A, M, M, L}, Activation::kELU, false, Activation::kIdentity, rng);
  reward_ = nn::MakeMlp<T>({L + A, M, M, 1}, Activation::kELU, false, Activation::kIdentity, rng);
  reward_.InitializeLayer(reward_.num_layers() - 1, {nn::InitScheme::kZero, 1.0}, rng);
  q1_ = MakeCritic<T>(L + A, M, rng);
  q2_ = MakeCritic<T>(L + A, M, rng);
  pi_ = nn::MakeMlp<T>({L, M, M, A}, Activation::kELU, false, Activation::kTanh, rng);
}

template <class T>
typename TdmpcModel<T>::Vector TdmpcModel<T>::model_parameters() const {
  Vector v(encoder_->num_parameters() + dynamics_.num_parameters() + reward_.num_parameters() +
           q1_.num_parameters() + q2_.num_parameters());
  nn::Index o = 0;
  for (const Vector* p : {&encoder_->parameters(), &dynamics_.parameters(), &reward_.parameters(),
                          &q1_.parameters(), &q2_.parameters()}) {
    Put(*p, &v, &o);
  }
  return v;
}

template <class T>
void TdmpcModel<T>::set_model_parameters(const Vector& theta) {
  if (theta.size() != model_parameters().size())
    throw std::invalid_argument("TdmpcModel: model parameter size");
  nn::Index o = 0;
  encoder_->set_parameters(Take(theta, encoder_->num_parameters(), &o));
  for (nn::Sequential<T>* net : {&dynamics_, &reward_, &q1_, &q2_})
    net->set_parameters(Take(theta, net->num_parameters(), &o));
}

template <class T>
std::vector<nn::ParameterTensor> TdmpcModel<T>::model_tensors() const {
  std::vector<nn::ParameterTensor> out;
  nn::Index o = 0;
  AddTensors<T>("encoder", encoder_->parameter_tensors(), encoder_->num_parameters(), &out, &o);
  AddTensors<T>("dynamics", dynamics_.parameter_tensors(), dynamics_.num_parameters(), &out, &o);
  AddTensors<T>("reward", reward_.parameter_tensors(), reward_.num_parameters(), &out, &o);
  AddTensors<T>("q1", q1_.parameter_tensors(), q1_.num_parameters(), &out, &o);
  AddTensors<T>("q2", q2_.parameter_tensors(), q2_.num_parameters(), &out, &o);
  return out;
}

template <class T>
std::vector<nn::ParameterTensor> TdmpcModel<T>::pi_tensors() const {
  return nn::PrefixedTensors("pi", pi_.parameter_tensors(), 0);
}

template <class T>
typename TdmpcModel<T>::Vector TdmpcModel<T>::target_source_parameters() const {
  Vector v(encoder_->num_parameters() + q1_.num_parameters() + q2_.num_parameters());
  nn::Index o = 0;
  for (const Vector* p : {&encoder_->parameters(), &q1_.parameters(), &q2_.parameters()}) Put(*p, &v, &o);
  return v;
}

template <class T>
typename TdmpcModel<T>::Vector TdmpcModel<T>::target_parameters() const {
  Vector v(encoder_->num_parameters() + q1_.num_parameters() + q2_.num_parameters());
  nn::Index o = 0;
  for (const Vector* p :
       {&target_encoder_->parameters(), &target_q1_.parameters(), &target_q2_.parameters()}) {
    Put(*p, &v, &o);
  }
  return v;
}

template <class T>
void TdmpcModel<T>::set_target_parameters(const Vector& theta) {
  if (theta.size() != target_parameters().size())
    throw std::invalid_argument("TdmpcModel: target parameter size");
  nn::Index o = 0;
  target_encoder_->set_parameters(Take(theta, target_encoder_->num_parameters(), &o));
  target_q1_.set_parameters(Take(theta, target_q1_.num_parameters(), &o));
  target_q2_.set_parameters(Take(theta, target_q2_.num_parameters(), &o));
}

template <class T>
std::vector<nn::ParameterTensor> TdmpcModel<T>::target_tensors() const {
  std::vector<nn::ParameterTensor> out;
  nn::Index o = 0;
  AddTensors<T>("encoder", target_encoder_->parameter_tensors(), target_encoder_->num_parameters(), &out, &o);
  AddTensors<T>("q1", target_q1_.parameter_tensors(), target_q1_.num_parameters(), &out, &o);
  AddTensors<T>("q2", target_q2_.parameter_tensors(), target_q2_.num_parameters(), &out, &o);
  return out;
}

template <class T>
typename TdmpcModel<T>::Matrix TdmpcModel<T>::Concat(const Matrix& Z, const Matrix& A) const {
  Matrix X(Z.rows() + A.rows(), Z.cols());
  X.topRows(Z.rows()) = Z;
  X.bottomRows(A.rows()) = A;
  return X;
}

template <class T>
void TdmpcModel<T>::Encode(const ObsBatchT<T>& obs, const nn::ForwardContext& ctx, Matrix* z) {
  encoder_->Encode(obs, ctx, z, &enc_eval_ws_);
}

template <class T>
void TdmpcModel<T>::EncodeBackward(const Matrix& dL_dz, Vector* grad) {
  encoder_->Backward(dL_dz, &enc_eval_ws_, grad);
}

template <class T>
void TdmpcModel<T>::Next(const Matrix& Z, const Matrix& A, Matrix* Z_next, Matrix* R) {
  const Matrix X = Concat(Z, A);
  *Z_next = dynamics_.Forward(X, &eval_ws_[1]);
  *R = reward_.Forward(X, &eval_ws_[2]);
}

template <class T>
void TdmpcModel<T>::Policy(const Matrix& Z, const Matrix& noise, Matrix* A) {
  *A = pi_.Forward(Z, &eval_ws_[0]);
  if (noise.size() > 0) *A = (*A + noise).cwiseMax(T(-1)).cwiseMin(T(1));
}

template <class T>
void TdmpcModel<T>::MinQ(const Matrix& Z, const Matrix& A, bool target, Matrix* q) {
  const Matrix X = Concat(Z, A);
  const Matrix& q1 = (target ? target_q1_ : q1_).Forward(X, &eval_ws_[3]);
  const Matrix& q2 = (target ? target_q2_ : q2_).Forward(X, &eval_ws_[4]);
  *q = q1.cwiseMin(q2);
}

template <class T>
void TdmpcModel<T>::MinQActionGradient(const Matrix& Z, const Matrix& A, Matrix* q, Matrix* dq_da) {
  const int N = static_cast<int>(Z.cols());
  const Matrix X = Concat(Z, A);
  const Matrix& q1 = q1_.Forward(X, &piq_ws_[0]);
  const Matrix& q2 = q2_.Forward(X, &piq_ws_[1]);
  Matrix d1 = Matrix::Zero(1, N), d2 = Matrix::Zero(1, N);
  q->resize(1, N);
  for (int n = 0; n < N; ++n) {
    const bool first = q1(0, n) <= q2(0, n);
    (*q)(0, n) = first ? q1(0, n) : q2(0, n);
    (first ? d1 : d2)(0, n) = T(1);
  }
  Matrix dx1, dx2;
  q1_.Backward(d1, &piq_ws_[0], &dx1, nullptr);
  q2_.Backward(d2, &piq_ws_[1], &dx2, nullptr);
  *dq_da = dx1.bottomRows(action_dim_) + dx2.bottomRows(action_dim_);
}

template <class T>
typename TdmpcModel<T>::Matrix TdmpcModel<T>::DrawNoise(int n, double std, Rng* rng) const {
  Matrix noise(action_dim_, n);
  const double clip = config_.noise_clip;
  for (nn::Index i = 0; i < noise.size(); ++i) {
    noise.data()[i] = static_cast<T>(std * std::clamp(rng->Normal(), -clip, clip));
  }
  return noise;
}

template <class T>
void TdmpcModel<T>::ComputeTargets(const Batch& batch, Rng* rng, Targets* out) {
  const int H = batch.horizon(), B = batch.batch_size();
  const nn::ForwardContext ctx{true, rng};
  out->z_next.resize(H);
  out->td.resize(H);
  Matrix z_online, a, q;
  for (int t = 0; t < H; ++t) {
    target_encoder_->Encode(batch.obs[t + 1], ctx, &out->z_next[t], &enc_eval_ws_);
    encoder_->Encode(batch.obs[t + 1], ctx, &z_online, &enc_eval_ws_);
    Policy(z_online, DrawNoise(B, config_.min_std, rng), &a);
    MinQ(z_online, a, /*target=*/true, &q);
    out->td[t] = batch.rewards[t] + static_cast<T>(config_.discount) * q;
  }
}

template <class T>
TdmpcLosses TdmpcModel<T>::ModelLoss(const Batch& batch, const Targets& targets, Rng* rng, Vector* grad,
                                     std::vector<Matrix>* zs, const Z0Adjoint& z0_adjoint) {
  const int H = batch.horizon(), B = batch.batch_size(), L = latent_dim_;
  if (H < 1 || B < 1 || static_cast<int>(targets.td.size()) != H)
    throw std::invalid_argument("ModelLoss: batch / targets");
  z_.resize(H + 1);
  x_.resize(H);
  dyn_ws_.resize(H);
  rew_ws_.resize(H);
  q1_ws_.resize(H);
  q2_ws_.resize(H);
  encoder_->Encode(batch.obs[0], nn::ForwardContext{rng != nullptr, rng}, &z_[0], &enc_ws_);
  std::vector<Matrix> dz(H + 1, Matrix::Zero(L, B)), dr(H), dq1(H), dq2(H);
  const bool weighted = batch.weights.size() > 0;
  if (weighted && (batch.weights.rows() != 1 || batch.weights.cols() != B))
    throw std::invalid_argument("ModelLoss: the batch's weights must be 1 x batch");
  TdmpcLosses loss;
  loss.td_error = Eigen::VectorXd::Zero(B);
  double rho_t = 1.0;
  for (int t = 0; t < H; ++t, rho_t *= config_.rho) {
    x_[t] = Concat(z_[t], batch.actions[t]);
    const Matrix& q1 = q1_.Forward(x_[t], &q1_ws_[t]);
    const Matrix& q2 = q2_.Forward(x_[t], &q2_ws_[t]);
    z_[t + 1] = dynamics_.Forward(x_[t], &dyn_ws_[t]);
    const Matrix& r = reward_.Forward(x_[t], &rew_ws_[t]);
    const double w = rho_t / (static_cast<double>(H) * B);
    const Matrix dc = z_[t + 1] - targets.z_next[t];
    const Matrix er = r - batch.rewards[t], e1 = q1 - targets.td[t], e2 = q2 - targets.td[t];
    loss.td_error += rho_t * (e1.cwiseAbs() + e2.cwiseAbs()).row(0).transpose().template cast<double>();
    if (weighted) {
      WeightedTerms(w, dc, er, e1, e2, batch.weights, &loss, &dz[t + 1], &dr[t], &dq1[t], &dq2[t]);
      continue;
    }
    loss.consistency += w * config_.consistency_coef * dc.squaredNorm() / L;
    loss.reward += w * config_.reward_coef * er.squaredNorm();
    loss.value += w * config_.value_coef * (e1.squaredNorm() + e2.squaredNorm());
    dz[t + 1] = static_cast<T>(2.0 * w * config_.consistency_coef / L) * dc;
    dr[t] = static_cast<T>(2.0 * w * config_.reward_coef) * er;
    dq1[t] = static_cast<T>(2.0 * w * config_.value_coef) * e1;
    dq2[t] = static_cast<T>(2.0 * w * config_.value_coef) * e2;
  }
  loss.total = loss.consistency + loss.reward + loss.value;
  if (zs != nullptr) *zs = z_;
  if (grad == nullptr) return loss;
  Matrix dz0_extra;
  if (z0_adjoint) {
    z0_adjoint(z_[0], &dz0_extra);
    if (dz0_extra.rows() != L || dz0_extra.cols() != B)
      throw std::invalid_argument("ModelLoss: the z0 adjoint must be latent_dim x batch");
  }
  UnrollBackward(batch, &dz, dr, dq1, dq2, z0_adjoint ? &dz0_extra : nullptr, grad);
  return loss;
}

template <class T>
void TdmpcModel<T>::WeightedTerms(double w, const Matrix& dc, const Matrix& er, const Matrix& e1,
                                  const Matrix& e2, const Matrix& weights, TdmpcLosses* loss, Matrix* dz,
                                  Matrix* dr, Matrix* dq1, Matrix* dq2) const {
  // Each column (sequence) b scaled by weights(0, b): the terms of ModelLoss's unweighted branch.
  const auto W = weights.row(0).array();
  const int L = latent_dim_;
  const Matrix dcw = (dc.array().rowwise() * W).matrix(), erw = (er.array() * W).matrix(),
               e1w = (e1.array() * W).matrix(), e2w = (e2.array() * W).matrix();
  loss->consistency += w * config_.consistency_coef * static_cast<double>(dc.cwiseProduct(dcw).sum()) / L;
  loss->reward += w * config_.reward_coef * static_cast<double>(er.cwiseProduct(erw).sum());
  loss->value +=
      w * config_.value_coef * static_cast<double>(e1.cwiseProduct(e1w).sum() + e2.cwiseProduct(e2w).sum());
  *dz = static_cast<T>(2.0 * w * config_.consistency_coef / L) * dcw;
  *dr = static_cast<T>(2.0 * w * config_.reward_coef) * erw;
  *dq1 = static_cast<T>(2.0 * w * config_.value_coef) * e1w;
  *dq2 = static_cast<T>(2.0 * w * config_.value_coef) * e2w;
}

template <class T>
void TdmpcModel<T>::UnrollBackward(const Batch& batch, std::vector<Matrix>* dz, const std::vector<Matrix>& dr,
                                   const std::vector<Matrix>& dq1, const std::vector<Matrix>& dq2,
                                   const Matrix* dz0_extra, Vector* grad) {
  const int H = batch.horizon(), L = latent_dim_;
  if (grad->size() != model_parameters().size()) throw std::invalid_argument("ModelLoss: gradient size");
  Vector g_enc = Vector::Zero(encoder_->num_parameters()), g_dyn = Vector::Zero(dynamics_.num_parameters()),
         g_rew = Vector::Zero(reward_.num_parameters()), g_q1 = Vector::Zero(q1_.num_parameters()),
         g_q2 = Vector::Zero(q2_.num_parameters());
  Matrix carry = Matrix::Zero(L, batch.batch_size()), dx, dx_sum;
  for (int t = H - 1; t >= 0; --t) {
    const Matrix gz = (*dz)[t + 1] + carry;  // dL/dz_{t+1}: its own consistency term and every later use
    dynamics_.Backward(gz, &dyn_ws_[t], &dx_sum, &g_dyn);
    reward_.Backward(dr[t], &rew_ws_[t], &dx, &g_rew);
    dx_sum += dx;
    q1_.Backward(dq1[t], &q1_ws_[t], &dx, &g_q1);
    dx_sum += dx;
    q2_.Backward(dq2[t], &q2_ws_[t], &dx, &g_q2);
    dx_sum += dx;
    carry = dx_sum.topRows(L);
  }
  if (dz0_extra != nullptr) carry += *dz0_extra;
  encoder_->Backward(carry, &enc_ws_, &g_enc);
  nn::Index o = 0;
  for (const Vector* g : {&g_enc, &g_dyn, &g_rew, &g_q1, &g_q2}) {
    grad->segment(o, g->size()) += *g;
    o += g->size();
  }
}

template <class T>
double TdmpcModel<T>::PiLoss(const Matrix& Z, const Matrix& weights, const Matrix& noise, Vector* grad) {
  const int N = static_cast<int>(Z.cols());
  const Matrix& mu = pi_.Forward(Z, &pi_ws_);
  const Matrix a = (mu + noise).cwiseMax(T(-1)).cwiseMin(T(1));
  const Matrix X = Concat(Z, a);
  const Matrix& q1 = q1_.Forward(X, &piq_ws_[0]);
  const Matrix& q2 = q2_.Forward(X, &piq_ws_[1]);
  double loss = 0.0;
  Matrix d1 = Matrix::Zero(1, N), d2 = Matrix::Zero(1, N);
  for (int n = 0; n < N; ++n) {
    const bool first = q1(0, n) <= q2(0, n);
    loss -= static_cast<double>(weights(0, n)) * static_cast<double>(first ? q1(0, n) : q2(0, n));
    (first ? d1 : d2)(0, n) = -weights(0, n);
  }
  if (grad == nullptr) return loss;
  Matrix dx1, dx2;
  q1_.Backward(d1, &piq_ws_[0], &dx1, nullptr);
  q2_.Backward(d2, &piq_ws_[1], &dx2, nullptr);
  // The clamp passes the gradient straight through (the reference's TruncatedNormal).
  const Matrix dmu = dx1.bottomRows(action_dim_) + dx2.bottomRows(action_dim_);
  pi_.Backward(dmu, &pi_ws_, nullptr, grad);
  return loss;
}

template class TdmpcModel<float>;
template class TdmpcModel<double>;

}  // namespace difftop
