#include "policy/difftop_policy.h"

#include <cmath>
#include <stdexcept>

#include "core/errors.h"
#include "core/yaml_io.h"

namespace difftop {

DemoDatasetOptions DiffTopPolicy::DatasetOptions(const DiffTopConfig& config, const std::string& obs_mode,
                                                 const ChunkedPolicy* /*base*/) {
  DemoDatasetOptions o;
  o.obs_mode = obs_mode;
  o.cameras = config.encoder.cameras;
  o.n_obs = config.n_obs;
  o.horizon = config.model.horizon;
  o.val_fraction = config.train.val_fraction;
  o.split_seed = config.train.seed;
  return o;
}

std::string DiffTopPolicy::AdoptBase(DiffTopConfig* config) {
  return std::string("difftop with init: ") + EnumName(config->init) +
         " takes no base policy (init: base starts from one)";
}

std::string DiffTopPolicy::BaseMismatch(const DiffTopConfig& config, const ChunkedPolicy& base) {
  if (base.horizon() >= config.model.horizon) return "";
  return "the base policy (" + base.kind() + ", horizon " + std::to_string(base.horizon()) +
         ") must predict at least model.horizon = " + std::to_string(config.model.horizon) + " actions";
}

namespace {

BasePolicy BaseIfUsed(const DiffTopConfig& config, BasePolicy&& base) {
  if (!DiffTopPolicy::UsesBase(config)) return {};
  if (!base) throw std::invalid_argument("DiffTopPolicy: init 'base' needs a base policy");
  if (const std::string why = DiffTopPolicy::BaseMismatch(config, *base.policy); !why.empty()) {
    throw std::invalid_argument("DiffTopPolicy: " + why);
  }
  return std::move(base);
}

}  // namespace

// The scratch of one Loss call: the forward results its backward steps need.
struct DiffTopPolicy::LossWork {
  Eigen::MatrixXf Z, dZ;                                          // z_0 per sample, and dL/dz_0
  Eigen::MatrixXf C, mu, logvar, raw_logvar, eps, var, sigma;     // the CVAE posterior sample
  std::vector<Eigen::VectorXf> a_star, dz0, dc;                   // solves and their gradients
  nn::Vector<float> g_solver;                                     // sum over the batch of dL_b/dtheta
  std::vector<SolveSummary> summaries;
  std::vector<Eigen::MatrixXf> zhat, diff;                        // latent consistency rollout
  Eigen::MatrixXf Y;                                              // its targets h(o_{t+k})
  int K = 0;                                                      // consistency steps
  bool with_dyn = false;
};

DiffTopPolicy::DiffTopPolicy(const DiffTopConfig& config, PolicyMetadata metadata, BasePolicy base)
    : LearnedPolicy({kKind, "", DatasetOptions(config, metadata.observation_mode), config.n_obs, config.model.horizon,
                     config.n_action_steps, config.train, config.obs_normalizer},
                    std::move(metadata), BaseIfUsed(config, std::move(base))),
      config_(config),
      work_(std::make_unique<LossWork>()) {
  CheckValid(config_, "DiffTopPolicy");
  Rng rng(config_.train.seed);
  encoder_ = MakeEncoder<float>(config_.encoder, observation_mode(), this->metadata().obs_dims, config_.n_obs, &rng);
  // The latent model's sizes come from the encoder and the task.
  config_.model.latent_dim = encoder_->latent_dim();
  config_.model.action_dim = action_dim();
  model_ = std::make_unique<LatentModel<float>>(config_.model, &rng);
  if (nc() > 0) posterior_ = nn::MakeMlp<float>(nz() + chunk_size(), 2 * nc(), config_.posterior, &rng);
  set_config_yaml(ToYaml(config_));
  optimizer_ = std::make_unique<TrajectoryOptimizer<float>>(model_.get(), config_.solver, config_.backward);
  batch_opt_ = std::make_unique<BatchTrajectoryOptimizer<float>>(model_.get(), config_.solver, config_.backward,
                                                                 config_.threads);
  dyn_ws_.resize(config_.model.horizon);
  AddParameterGroup("encoder", encoder_.get());
  AddParameterGroup("dynamics", &model_->mutable_dynamics());
  AddParameterGroup("cost", &model_->mutable_cost());
  AddParameterGroup("posterior", &posterior_);
}

DiffTopPolicy::~DiffTopPolicy() = default;

void DiffTopPolicy::OnEpisodeStart(uint64_t seed) { rng_ = Rng(EpisodeSeed("difftop", "act", seed)); }

void DiffTopPolicy::PrepareTraining(const DemoDataset& data) {
  if (config_.init == DiffTopInit::kBase) base_cache_.Fill(mutable_base(), data);
}

Eigen::MatrixXf DiffTopPolicy::InitialChunks(const ObsBatch& raw, const std::vector<SampleIndex>* samples, Rng* rng) {
  const int n = chunk_size(), B = raw.batch_size;
  Eigen::MatrixXf A0 = Eigen::MatrixXf::Zero(n, B);
  if (config_.init == DiffTopInit::kZero) return A0;
  if (config_.init == DiffTopInit::kGaussian) {
    for (int b = 0; b < B; ++b) {
      for (int i = 0; i < n; ++i) {
        A0(i, b) = static_cast<float>(std::clamp(config_.init_std * rng->Normal(), -1.0, 1.0));
      }
    }
    return A0;
  }
  if (samples != nullptr && !base_cache_.empty()) {
    for (int b = 0; b < B; ++b) A0.col(b) = base_cache_.chunk((*samples)[b]).head(n);
    return A0;
  }
  std::deque<Observation> history;
  for (int b = 0; b < B; ++b) {
    history.clear();
    for (int f = 0; f < raw.n_obs; ++f) history.push_back(GetObsFrame(raw, metadata().obs_dims, b, f));
    const Eigen::MatrixXf chunk = mutable_base()->PredictChunkFrom(history);
    A0.col(b) = Eigen::Map<const Eigen::VectorXf>(chunk.data(), n).cwiseMax(-1.0f).cwiseMin(1.0f);
  }
  return A0;
}

// The loss is a list of steps sharing work_: encode, start, sample the CVAE latent, solve (the BC term
// with its gradient through the solver), roll the dynamics (the latent-consistency term); then the
// backward steps add into dL/dz_0 in that order and the encoder takes it.
double DiffTopPolicy::Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) {
  const int B = batch.size(), n = chunk_size();
  if (batch.actions.rows() != n || batch.actions.cols() != B) {
    throw std::invalid_argument("DiffTopPolicy::Loss: the batch's chunks are " + std::to_string(batch.actions.rows()) +
                                " x " + std::to_string(batch.actions.cols()) + ", expected " + std::to_string(n) +
                                " x " + std::to_string(B));
  }
  Rng local(0);
  Rng* rng = ctx.rng != nullptr ? ctx.rng : &local;
  const Eigen::MatrixXf& A_expert = batch.actions;
  EncodeBatch(batch, ctx);
  const Eigen::MatrixXf A0 = InitialChunks(batch.obs, &batch.samples, rng);  // draws before the posterior
  const double kl = SamplePosterior(A_expert, ctx, rng);
  const bool want_grad = grad != nullptr;
  const double bc = SolveBatch(A0, A_expert, want_grad);
  const double dyn = LatentConsistency(batch, ctx);
  const double loss = config_.w_bc * bc + config_.w_dyn * dyn + config_.w_kl * kl;
  int failures = 0;
  for (const SolveSummary& s : work_->summaries) failures += s.numerical_failure ? 1 : 0;
  last_terms_ = {{"bc", bc}, {"dyn", dyn}, {"kl", kl}, {"solver_failures", static_cast<double>(failures) / B}};
  if (!want_grad) return loss;

  // Gradients, in the flat layout [encoder; dynamics; cost; posterior].
  const nn::Index ne = encoder_->num_parameters(), nm = model_->num_parameters(), np = posterior_.num_parameters();
  if (grad->size() != ne + nm + np) throw std::invalid_argument("DiffTopPolicy::Loss: grad has the wrong size");
  LossWork& w = *work_;
  nn::Vector<float> g_model = w.g_solver;  // summed in problem order by the batch optimizer
  Eigen::MatrixXf dC = Eigen::MatrixXf::Zero(nc(), B);
  for (int b = 0; b < B; ++b) {
    w.dZ.col(b) += w.dz0[b];
    if (nc() > 0) dC.col(b) = w.dc[b];
  }
  BackwardLatentConsistency(&g_model);
  nn::Vector<float> g_post = nn::Vector<float>::Zero(np);
  if (nc() > 0) BackwardPosterior(dC, &g_post);
  nn::Vector<float> g_enc = nn::Vector<float>::Zero(ne);
  encoder_->Backward(w.dZ, &enc_ws_, &g_enc);
  grad->head(ne) += g_enc;
  grad->segment(ne, nm) += g_model;
  if (np > 0) grad->tail(np) += g_post;
  return loss;
}

void DiffTopPolicy::EncodeBatch(const DemoBatch& batch, const nn::ForwardContext& ctx) {
  obs_ = batch.obs;
  normalizers().Apply(&obs_);
  encoder_->Encode(obs_, ctx, &work_->Z, &enc_ws_);
  work_->dZ = Eigen::MatrixXf::Zero(nz(), batch.size());
}

// c = mu + sigma * eps from q(c | z_0, A_expert); returns the KL term (mean over the batch).
double DiffTopPolicy::SamplePosterior(const Eigen::MatrixXf& A_expert, const nn::ForwardContext& ctx, Rng* rng) {
  LossWork& w = *work_;
  const int B = static_cast<int>(A_expert.cols());
  w.C = Eigen::MatrixXf::Zero(nc(), B);
  if (nc() == 0) return 0.0;
  Eigen::MatrixXf in(nz() + chunk_size(), B);
  in << w.Z, A_expert;
  const Eigen::MatrixXf& out = posterior_.Forward(in, &post_ws_, ctx);
  w.mu = out.topRows(nc());
  w.raw_logvar = out.bottomRows(nc());
  w.logvar = w.raw_logvar.cwiseMax(-10.0f).cwiseMin(10.0f);
  w.eps.resize(nc(), B);
  for (int b = 0; b < B; ++b) {
    for (int i = 0; i < nc(); ++i) w.eps(i, b) = static_cast<float>(rng->Normal());
  }
  // exp elementwise with std::exp (nc x B values; Eigen's vectorized exp trips GCC 12's -Wuninitialized
  // false positive in its AVX-512 headers, PR 105593).
  w.var = w.logvar.unaryExpr([](float x) { return std::exp(x); });
  w.sigma = w.logvar.unaryExpr([](float x) { return std::exp(0.5f * x); });
  w.C = w.mu + w.sigma.cwiseProduct(w.eps);
  return 0.5 * static_cast<double>((w.mu.array().square() + w.var.array() - 1.0f - w.logvar.array()).sum()) / B;
}

// Solves every sample from A0 and, with want_grad, differentiates the BC term through the solver;
// returns the BC term (mean over the batch of the per-sample mean squared error).
double DiffTopPolicy::SolveBatch(const Eigen::MatrixXf& A0, const Eigen::MatrixXf& A_expert, bool want_grad) {
  LossWork& w = *work_;
  const int B = static_cast<int>(A_expert.cols()), n = chunk_size();
  std::vector<Eigen::VectorXf> z0(B), c(B), init(B);
  for (int b = 0; b < B; ++b) {
    z0[b] = w.Z.col(b);
    c[b] = w.C.col(b);
    init[b] = A0.col(b);
  }
  const float scale = static_cast<float>(2.0 * config_.w_bc / (static_cast<double>(n) * B));
  BatchTrajectoryOptimizer<float>::LossGradient loss_gradient;
  if (want_grad) {
    loss_gradient = [&](int b, const Eigen::VectorXf& a) { return Eigen::VectorXf(scale * (a - A_expert.col(b))); };
  }
  batch_opt_->SolveAndBackward(z0, c, init, &w.a_star, &w.summaries, loss_gradient, /*grads=*/nullptr,
                               want_grad ? &w.dz0 : nullptr, want_grad ? &w.dc : nullptr, /*backward=*/nullptr,
                               want_grad ? &w.g_solver : nullptr);
  double bc = 0.0;
  for (int b = 0; b < B; ++b) {
    bc += static_cast<double>((w.a_star[b] - A_expert.col(b)).squaredNorm()) / n;
    if (w.summaries[b].numerical_failure) ++training_failures_;
  }
  return bc / B;
}

// Latent consistency: zhat_{k+1} = d(zhat_k, a_k) against stopgrad(h(o_{t+k+1})), k < K; returns the
// term (0 without next observations or with w_dyn = 0).
double DiffTopPolicy::LatentConsistency(const DemoBatch& batch, const nn::ForwardContext& ctx) {
  LossWork& w = *work_;
  const int B = batch.size(), H = config_.model.horizon, na = action_dim();
  w.with_dyn = config_.w_dyn > 0.0 && batch.next_obs.batch_size == B * H;
  w.K = config_.dyn_steps > 0 ? std::min(config_.dyn_steps, H) : H;
  if (!w.with_dyn) return 0.0;
  const int K = w.K;
  // Targets h(o_{t+k}), k = 1 .. K: window b * H + k - 1 of next_obs; no augmentation, no gradient.
  if (K == H) {
    next_obs_ = batch.next_obs;
  } else {
    std::vector<int> windows;
    for (int b = 0; b < B; ++b) {
      for (int k = 0; k < K; ++k) windows.push_back(b * H + k);
    }
    SelectWindows(batch.next_obs, metadata().obs_dims, windows, &next_obs_);
  }
  normalizers().Apply(&next_obs_);
  encoder_->Encode(next_obs_, nn::ForwardContext{}, &w.Y, &target_ws_);
  const nn::Sequential<float>& dynamics = model_->dynamics();
  w.zhat.assign(K + 1, Eigen::MatrixXf());
  w.diff.assign(K, Eigen::MatrixXf());
  w.zhat[0] = w.Z;
  Eigen::MatrixXf x(nz() + na, B);
  double dyn = 0.0;
  for (int k = 0; k < K; ++k) {
    x << w.zhat[k], batch.actions.middleRows(k * na, na);
    w.zhat[k + 1] = dynamics.Forward(x, &dyn_ws_[k], ctx);
    if (config_.model.residual_dynamics) w.zhat[k + 1] += w.zhat[k];
    w.diff[k].resize(nz(), B);
    const double weight = std::pow(config_.dyn_discount, k);
    for (int b = 0; b < B; ++b) {
      const bool real = k + 1 <= batch.num_valid_next_obs[b];
      w.diff[k].col(b) =
          real ? Eigen::VectorXf(w.zhat[k + 1].col(b) - w.Y.col(b * K + k)) : Eigen::VectorXf::Zero(nz());
      dyn += weight * static_cast<double>(w.diff[k].col(b).squaredNorm()) / nz();
    }
  }
  return dyn / B;
}

// Backward of LatentConsistency: the dynamics' gradient into the head of *g_model, dL/dz_0 into work_.dZ.
void DiffTopPolicy::BackwardLatentConsistency(nn::Vector<float>* g_model) {
  LossWork& w = *work_;
  if (!w.with_dyn) return;
  const int B = static_cast<int>(w.Z.cols());
  const nn::Sequential<float>& dynamics = model_->dynamics();
  nn::Vector<float> g_dyn = nn::Vector<float>::Zero(dynamics.num_parameters());
  Eigen::MatrixXf dz = Eigen::MatrixXf::Zero(nz(), B), dx;
  for (int k = w.K - 1; k >= 0; --k) {
    const float weight = static_cast<float>(config_.w_dyn * std::pow(config_.dyn_discount, k) * 2.0 / (nz() * B));
    dz += weight * w.diff[k];
    dynamics.Backward(dz, &dyn_ws_[k], &dx, &g_dyn);
    if (config_.model.residual_dynamics) {
      dz += dx.topRows(nz());
    } else {
      dz = dx.topRows(nz());
    }
  }
  w.dZ += dz;
  g_model->head(dynamics.num_parameters()) += g_dyn;
}

// Backward of SamplePosterior for dL/dc = dC (from the solver) plus the KL term: into *g_post and work_.dZ.
void DiffTopPolicy::BackwardPosterior(const Eigen::MatrixXf& dC, nn::Vector<float>* g_post) {
  LossWork& w = *work_;
  const int B = static_cast<int>(dC.cols());
  // c = mu + exp(logvar / 2) eps; KL = 1/2 sum (mu^2 + exp(logvar) - 1 - logvar), mean over the batch.
  const float kw = static_cast<float>(config_.w_kl / B);
  Eigen::MatrixXf dout(2 * nc(), B);
  dout.topRows(nc()) = dC + kw * w.mu;
  Eigen::ArrayXXf dlv = dC.array() * w.eps.array() * 0.5f * w.sigma.array() + kw * 0.5f * (w.var.array() - 1.0f);
  dlv = (w.raw_logvar.array() > -10.0f && w.raw_logvar.array() < 10.0f).select(dlv, 0.0f);  // the clamp's
  dout.bottomRows(nc()) = dlv.matrix();
  Eigen::MatrixXf din;
  posterior_.Backward(dout, &post_ws_, &din, g_post);
  w.dZ += din.topRows(nz());
}

Eigen::MatrixXf DiffTopPolicy::PredictChunk(const std::deque<Observation>& history) {
  const int n = chunk_size();
  window_.Resize(metadata().obs_dims, 1, n_obs());
  for (int f = 0; f < n_obs(); ++f) SetObsFrame(history[f], metadata().obs_dims, 0, f, &window_);
  Eigen::VectorXf a0;
  if (config_.init == DiffTopInit::kBase) {
    const Eigen::MatrixXf chunk = mutable_base()->PredictChunkFrom(history);
    a0 = Eigen::Map<const Eigen::VectorXf>(chunk.data(), n).cwiseMax(-1.0f).cwiseMin(1.0f);
  } else {
    a0 = InitialChunks(window_, nullptr, &rng_).col(0);
  }
  obs_ = window_;
  normalizers().Apply(&obs_);
  Eigen::MatrixXf Z;
  encoder_->Encode(obs_, nn::ForwardContext{}, &Z, &enc_ws_);
  Eigen::VectorXf c = Eigen::VectorXf::Zero(nc());
  if (config_.test_latent == TestLatent::kSample) {
    for (int i = 0; i < nc(); ++i) c[i] = static_cast<float>(rng_.Normal());
  }
  Eigen::VectorXf a_star;
  const SolveSummary s = optimizer_->Solve(Z.col(0), c, a0, &a_star);
  ++stats_.predictions;
  if (s.numerical_failure) {
    ++stats_.numerical_failures;
    stats_.last_failure = s.failure;
  }
  return Eigen::Map<const Eigen::MatrixXf>(a_star.data(), action_dim(), horizon());
}

}  // namespace difftop
