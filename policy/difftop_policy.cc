#include "policy/difftop_policy.h"

#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "baselines/base_policy.h"
#include "core/errors.h"
#include "core/paths.h"
#include "core/yaml_io.h"

namespace difftop {
namespace {

// The latent model's config completed with the sizes that come from the encoder and the task.
LatentModelConfig ModelConfig(const DiffTopConfig& c, int latent_dim, int action_dim) {
  LatentModelConfig m = c.model;
  m.latent_dim = latent_dim;
  m.action_dim = action_dim;
  return m;
}

}  // namespace

std::string DiffTopConfigPath(const std::string& name) { return RepoRoot() + "/policy/configs/" + name + ".yaml"; }

DemoDatasetOptions DiffTopDatasetOptions(const DiffTopConfig& config, const std::string& obs_mode) {
  DemoDatasetOptions o;
  o.obs_mode = obs_mode;
  o.cameras = config.encoder.cameras;
  o.n_obs = config.n_obs;
  o.horizon = config.model.horizon;
  o.val_fraction = config.train.val_fraction;
  o.split_seed = config.train.seed;
  return o;
}

DiffTopPolicy::DiffTopPolicy(const DiffTopConfig& config, PolicyMetadata metadata, std::unique_ptr<ChunkedPolicy> base,
                             std::string base_dir)
    : ChunkedPolicy(config.n_obs, config.model.horizon, config.n_action_steps),
      config_(config),
      metadata_(std::move(metadata)),
      base_(std::move(base)),
      base_dir_(std::move(base_dir)) {
  metadata_.policy_kind = "difftop";
  const int na = metadata_.action_dim;
  if (na < 1) throw std::invalid_argument("DiffTopPolicy: metadata.action_dim must be positive");
  if (config_.init == "base") {
    if (!base_) throw std::invalid_argument("DiffTopPolicy: init 'base' needs a base policy");
    if (base_->action_dim() != na || base_->horizon() < config_.model.horizon) {
      throw std::invalid_argument("DiffTopPolicy: the base policy (" + base_->kind() + ", horizon " +
                                  std::to_string(base_->horizon()) + ", action_dim " +
                                  std::to_string(base_->action_dim()) + ") must predict at least " +
                                  std::to_string(config_.model.horizon) + " actions of " + std::to_string(na));
    }
    if (base_->observation_mode() != metadata_.observation_mode) {
      throw std::invalid_argument("DiffTopPolicy: the base policy observes '" + base_->observation_mode() +
                                  "', DiffTOP '" + metadata_.observation_mode + "'");
    }
  } else {
    base_.reset();
  }
  Rng rng(config_.train.seed);
  encoder_ = MakeEncoder<float>(config_.encoder, metadata_.observation_mode, metadata_.obs_dims, config_.n_obs, &rng);
  config_.model = ModelConfig(config_, encoder_->latent_dim(), na);
  model_ = std::make_unique<LatentModel<float>>(config_.model, &rng);
  if (nc() > 0) posterior_ = nn::MakeMlp<float>(nz() + chunk_size(), 2 * nc(), config_.posterior, &rng);
  metadata_.policy_config_yaml = ToYaml(config_);
  normalizers_ = ObsNormalizers::Identity(metadata_.obs_dims);
  optimizer_ = std::make_unique<TrajectoryOptimizer<float>>(model_.get(), config_.solver, config_.backward);
  batch_opt_ = std::make_unique<BatchTrajectoryOptimizer<float>>(model_.get(), config_.solver, config_.backward,
                                                                 config_.threads);
  dyn_ws_.resize(config_.model.horizon);
}

void DiffTopPolicy::set_normalizers(ObsNormalizers normalizers) {
  normalizers.CheckFits(metadata_.obs_dims, "DiffTopPolicy::set_normalizers");
  normalizers_ = std::move(normalizers);
}

std::vector<nn::ParameterTensor> DiffTopPolicy::parameter_tensors() const {
  std::vector<nn::ParameterTensor> out = nn::PrefixedTensors("encoder", encoder_->parameter_tensors(), 0);
  nn::Index off = encoder_->num_parameters();
  auto append = [&](const std::string& prefix, const nn::Sequential<float>& net) {
    for (nn::ParameterTensor& t : nn::PrefixedTensors(prefix, net.parameter_tensors(), off)) out.push_back(std::move(t));
    off += net.num_parameters();
  };
  append("dynamics", model_->dynamics());
  append("cost", model_->cost());
  append("posterior", posterior_);
  return out;
}

nn::Vector<float> DiffTopPolicy::GetParameters() const {
  return ConcatParameters({encoder_->parameters(), model_->parameters(), posterior_.parameters()});
}

void DiffTopPolicy::SetParameters(const nn::Vector<float>& theta) {
  const ParameterSlices parts(
      theta, {encoder_->num_parameters(), model_->num_parameters(), posterior_.num_parameters()},
      "DiffTopPolicy::SetParameters");
  encoder_->mutable_parameters()->noalias() = parts[0];
  model_->set_parameters(parts[1]);
  if (posterior_.num_parameters() > 0) posterior_.mutable_parameters()->noalias() = parts[2];
}

void DiffTopPolicy::OnReset(uint64_t seed) {
  rng_ = Rng(EpisodeSeed("difftop", "act", seed));
  if (base_) base_->Reset(seed);  // recurrent bases start their episode too
}

Eigen::MatrixXf DiffTopPolicy::InitialChunks(const ObsBatch& raw, const std::vector<SampleIndex>* samples, Rng* rng) {
  const int n = chunk_size(), B = raw.batch_size;
  Eigen::MatrixXf A0 = Eigen::MatrixXf::Zero(n, B);
  if (config_.init == "zero") return A0;
  if (config_.init == "gaussian") {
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
    for (int f = 0; f < raw.n_obs; ++f) history.push_back(GetObsFrame(raw, metadata_.obs_dims, b, f));
    const Eigen::MatrixXf chunk = base_->PredictChunkFrom(history);
    A0.col(b) = Eigen::Map<const Eigen::VectorXf>(chunk.data(), n).cwiseMax(-1.0f).cwiseMin(1.0f);
  }
  return A0;
}

double DiffTopPolicy::Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) {
  const int B = batch.size(), H = config_.model.horizon, na = action_dim(), n = chunk_size();
  if (batch.actions.rows() != n || batch.actions.cols() != B) {
    throw std::invalid_argument("DiffTopPolicy::Loss: the batch's chunks are " + std::to_string(batch.actions.rows()) +
                                " x " + std::to_string(batch.actions.cols()) + ", expected " + std::to_string(n) +
                                " x " + std::to_string(B));
  }
  Rng local(0);
  Rng* rng = ctx.rng != nullptr ? ctx.rng : &local;
  // 1. z_0 = h(o).
  obs_ = batch.obs;
  normalizers_.Apply(&obs_);
  Eigen::MatrixXf Z;
  encoder_->Encode(obs_, ctx, &Z, &enc_ws_);
  Eigen::MatrixXf dZ = Eigen::MatrixXf::Zero(nz(), B);
  // 2. Initial chunks (the frozen base's, cached per sample).
  const Eigen::MatrixXf A0 = InitialChunks(batch.obs, &batch.samples, rng);
  const Eigen::MatrixXf& Aexp = batch.actions;
  // 3. CVAE posterior c = mu + sigma * eps.
  Eigen::MatrixXf C = Eigen::MatrixXf::Zero(nc(), B), mu, logvar, raw_logvar, eps, var, sigma;
  double kl = 0.0;
  if (nc() > 0) {
    Eigen::MatrixXf in(nz() + n, B);
    in << Z, Aexp;
    const Eigen::MatrixXf& out = posterior_.Forward(in, &post_ws_, ctx);
    mu = out.topRows(nc());
    raw_logvar = out.bottomRows(nc());
    logvar = raw_logvar.cwiseMax(-10.0f).cwiseMin(10.0f);
    eps.resize(nc(), B);
    for (int b = 0; b < B; ++b) {
      for (int i = 0; i < nc(); ++i) eps(i, b) = static_cast<float>(rng->Normal());
    }
    // exp elementwise with std::exp (nc x B values; Eigen's vectorized exp trips GCC 12's -Wuninitialized
    // false positive in its AVX-512 headers, PR 105593).
    var = logvar.unaryExpr([](float x) { return std::exp(x); });
    sigma = logvar.unaryExpr([](float x) { return std::exp(0.5f * x); });
    C = mu + sigma.cwiseProduct(eps);
    kl = 0.5 * static_cast<double>((mu.array().square() + var.array() - 1.0f - logvar.array()).sum()) / B;
  }
  // 4. Solve every sample and differentiate the BC term through the solver.
  std::vector<Eigen::VectorXf> z0(B), c(B), init(B), a_star, grads, dz0, dc;
  for (int b = 0; b < B; ++b) {
    z0[b] = Z.col(b);
    c[b] = C.col(b);
    init[b] = A0.col(b);
  }
  const float scale = static_cast<float>(2.0 * config_.w_bc / (static_cast<double>(n) * B));
  BatchTrajectoryOptimizer<float>::LossGradient loss_gradient;
  if (grad != nullptr) {
    loss_gradient = [&](int b, const Eigen::VectorXf& a) { return Eigen::VectorXf(scale * (a - Aexp.col(b))); };
  }
  std::vector<SolveSummary> summaries;
  std::vector<BackwardSummary> backward;
  const bool want_grad = grad != nullptr;
  batch_opt_->SolveAndBackward(z0, c, init, &a_star, &summaries, loss_gradient,
                               want_grad ? &grads : nullptr, want_grad ? &dz0 : nullptr,
                               want_grad ? &dc : nullptr, want_grad ? &backward : nullptr);
  double bc = 0.0;
  for (int b = 0; b < B; ++b) {
    bc += static_cast<double>((a_star[b] - Aexp.col(b)).squaredNorm()) / n;
    if (summaries[b].numerical_failure) ++training_failures_;
  }
  bc /= B;
  // 5. Latent consistency: zhat_{k+1} = d(zhat_k, a_k) against stopgrad(h(o_{t+k+1})).
  double dyn = 0.0;
  std::vector<Eigen::MatrixXf> zhat, diff;
  Eigen::MatrixXf Y;
  const bool with_dyn = config_.w_dyn > 0.0 && batch.next_obs.batch_size == B * H;
  const nn::Sequential<float>& dynamics = model_->dynamics();
  const int K = config_.dyn_steps > 0 ? std::min(config_.dyn_steps, H) : H;
  if (with_dyn) {
    // Targets h(o_{t+k}), k = 1 .. K: window b * H + k - 1 of next_obs; no augmentation, no gradient.
    if (K == H) {
      next_obs_ = batch.next_obs;
    } else {
      std::vector<int> windows;
      for (int b = 0; b < B; ++b) {
        for (int k = 0; k < K; ++k) windows.push_back(b * H + k);
      }
      SelectWindows(batch.next_obs, metadata_.obs_dims, windows, &next_obs_);
    }
    normalizers_.Apply(&next_obs_);
    encoder_->Encode(next_obs_, nn::ForwardContext{}, &Y, &target_ws_);
    zhat.assign(K + 1, Eigen::MatrixXf());
    diff.assign(K, Eigen::MatrixXf());
    zhat[0] = Z;
    Eigen::MatrixXf x(nz() + na, B);
    for (int k = 0; k < K; ++k) {
      x << zhat[k], Aexp.middleRows(k * na, na);
      zhat[k + 1] = dynamics.Forward(x, &dyn_ws_[k], ctx);
      if (config_.model.residual_dynamics) zhat[k + 1] += zhat[k];
      diff[k].resize(nz(), B);
      const double w = std::pow(config_.dyn_discount, k);
      for (int b = 0; b < B; ++b) {
        const bool real = k + 1 <= batch.num_valid_next_obs[b];
        diff[k].col(b) = real ? Eigen::VectorXf(zhat[k + 1].col(b) - Y.col(b * K + k)) : Eigen::VectorXf::Zero(nz());
        dyn += w * static_cast<double>(diff[k].col(b).squaredNorm()) / nz();
      }
    }
    dyn /= B;
  }
  const double loss = config_.w_bc * bc + config_.w_dyn * dyn + config_.w_kl * kl;
  int failures = 0;
  for (const SolveSummary& s : summaries) failures += s.numerical_failure ? 1 : 0;
  last_terms_ = {{"bc", bc}, {"dyn", dyn}, {"kl", kl}, {"solver_failures", static_cast<double>(failures) / B}};
  if (!want_grad) return loss;

  // Gradients, in the flat layout [encoder; dynamics; cost; posterior].
  const nn::Index ne = encoder_->num_parameters(), nm = model_->num_parameters(), np = posterior_.num_parameters();
  if (grad->size() != ne + nm + np) throw std::invalid_argument("DiffTopPolicy::Loss: grad has the wrong size");
  nn::Vector<float> g_model = nn::Vector<float>::Zero(nm);
  Eigen::MatrixXf dC = Eigen::MatrixXf::Zero(nc(), B);
  for (int b = 0; b < B; ++b) {
    g_model += grads[b];
    dZ.col(b) += dz0[b];
    if (nc() > 0) dC.col(b) = dc[b];
  }
  if (with_dyn) {
    nn::Vector<float> g_dyn = nn::Vector<float>::Zero(dynamics.num_parameters());
    Eigen::MatrixXf dz = Eigen::MatrixXf::Zero(nz(), B), dx;
    for (int k = K - 1; k >= 0; --k) {
      const float w = static_cast<float>(config_.w_dyn * std::pow(config_.dyn_discount, k) * 2.0 / (nz() * B));
      dz += w * diff[k];
      dynamics.Backward(dz, &dyn_ws_[k], &dx, &g_dyn);
      if (config_.model.residual_dynamics) {
        dz += dx.topRows(nz());
      } else {
        dz = dx.topRows(nz());
      }
    }
    dZ += dz;
    g_model.head(dynamics.num_parameters()) += g_dyn;
  }
  nn::Vector<float> g_post = nn::Vector<float>::Zero(np);
  if (nc() > 0) {
    // c = mu + exp(logvar / 2) eps; KL = 1/2 sum (mu^2 + exp(logvar) - 1 - logvar), mean over the batch.
    const float kw = static_cast<float>(config_.w_kl / B);
    Eigen::MatrixXf dout(2 * nc(), B);
    dout.topRows(nc()) = dC + kw * mu;
    Eigen::ArrayXXf dlv = dC.array() * eps.array() * 0.5f * sigma.array() + kw * 0.5f * (var.array() - 1.0f);
    dlv = (raw_logvar.array() > -10.0f && raw_logvar.array() < 10.0f).select(dlv, 0.0f);  // the clamp's
    dout.bottomRows(nc()) = dlv.matrix();
    Eigen::MatrixXf din;
    posterior_.Backward(dout, &post_ws_, &din, &g_post);
    dZ += din.topRows(nz());
  }
  nn::Vector<float> g_enc = nn::Vector<float>::Zero(ne);
  encoder_->Backward(dZ, &enc_ws_, &g_enc);
  grad->head(ne) += g_enc;
  grad->segment(ne, nm) += g_model;
  if (np > 0) grad->tail(np) += g_post;
  return loss;
}

Eigen::MatrixXf DiffTopPolicy::PredictChunk(const std::deque<Observation>& history) {
  const int n = chunk_size();
  window_.Resize(metadata_.obs_dims, 1, n_obs());
  for (int f = 0; f < n_obs(); ++f) SetObsFrame(history[f], metadata_.obs_dims, 0, f, &window_);
  Eigen::VectorXf a0;
  if (config_.init == "base") {
    const Eigen::MatrixXf chunk = base_->PredictChunkFrom(history);
    a0 = Eigen::Map<const Eigen::VectorXf>(chunk.data(), n).cwiseMax(-1.0f).cwiseMin(1.0f);
  } else {
    a0 = InitialChunks(window_, nullptr, &rng_).col(0);
  }
  obs_ = window_;
  normalizers_.Apply(&obs_);
  Eigen::MatrixXf Z;
  encoder_->Encode(obs_, nn::ForwardContext{}, &Z, &enc_ws_);
  Eigen::VectorXf c = Eigen::VectorXf::Zero(nc());
  if (config_.test_latent == "sample") {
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

TrainSummary DiffTopPolicy::Train(const DemoDataset& data, const TrainOptions& options) {
  if (data.options().obs_mode != observation_mode() || !(data.dims() == metadata_.obs_dims) ||
      data.action_dim() != action_dim() || data.n_obs() != n_obs() || data.horizon() != horizon()) {
    throw std::invalid_argument("DiffTopPolicy::Train: the dataset (mode " + data.options().obs_mode + ", n_obs " +
                                std::to_string(data.n_obs()) + ", horizon " + std::to_string(data.horizon()) +
                                ") does not fit the policy (mode " + observation_mode() + ", n_obs " +
                                std::to_string(n_obs()) + ", horizon " + std::to_string(horizon()) + ")");
  }
  set_normalizers(data.FitObsNormalizers(config_.obs_normalizer));
  if (config_.init == "base") base_cache_.Fill(base_.get(), data);
  if (base_ && !options.out_dir.empty()) SaveBaseBeside(*base_, base_dir_, options.out_dir);
  return RunTraining(config_.train, data, this, options);
}

void DiffTopPolicy::WriteCheckpoint(CheckpointWriter* w) const {
  WritePolicyMetadata(metadata_, w);
  w->WriteParameters("encoder", encoder_->parameter_tensors(), encoder_->parameters());
  if (model_->vector_form()) w->WriteNetwork("dynamics", model_->dynamics());
  w->WriteNetwork("cost", model_->cost());
  if (nc() > 0) w->WriteNetwork("posterior", posterior_);
  WriteObsNormalizers(normalizers_, action_dim(), w);
}

void DiffTopPolicy::Save(const std::string& dir) const {
  if (base_) SaveBaseBeside(*base_, base_dir_, dir);
  SaveModelCheckpoint(*this, dir);
}

std::unique_ptr<DiffTopPolicy> DiffTopPolicy::Load(const std::string& dir) {
  const CheckpointReader r(CheckpointPath(dir));
  const PolicyMetadata m = ReadPolicyMetadataOfKind(r, "difftop");
  const DiffTopConfig config = ReadPolicyConfig<DiffTopConfig>(r, m);
  std::unique_ptr<ChunkedPolicy> base;
  if (config.init == "base") base = LoadBasePolicy(dir + "/base");
  auto policy = std::make_unique<DiffTopPolicy>(config, m, std::move(base), config.init == "base" ? dir + "/base" : "");
  nn::Vector<float> flat;
  r.ReadParameters("encoder", policy->encoder_->parameter_tensors(), &flat);
  policy->encoder_->set_parameters(flat);
  if (policy->model_->vector_form()) r.ReadNetwork("dynamics", &policy->model_->mutable_dynamics());
  r.ReadNetwork("cost", &policy->model_->mutable_cost());
  if (policy->nc() > 0) r.ReadNetwork("posterior", &policy->posterior_);
  policy->set_normalizers(ReadObsNormalizers(r, m.obs_dims));
  return policy;
}

std::unique_ptr<DiffTopPolicy> TrainDiffTop(const TrainRequest& request, TrainSummary* summary) {
  const std::string path = request.config_path.empty() ? DiffTopConfigPath() : request.config_path;
  DiffTopConfig config = LoadYamlFile<DiffTopConfig>(path, "difftop");
  ApplyTrainOverrides(request, &config.train);
  if (config.init == "base" && request.base_dir.empty()) {
    throw ConfigError({"--base", 0, 0}, "difftop with init: base needs --base <checkpoint dir of the base policy> "
                                        "(train one first, e.g. difftop train --policy bc ...), or set init: zero "
                                        "or gaussian in " + path);
  }
  if (config.init != "base" && !request.base_dir.empty()) {
    throw ConfigError({"--base", 0, 0}, "difftop with init: " + config.init + " takes no base policy");
  }
  const DemoDataset data(request.demos_path, DiffTopDatasetOptions(config, request.obs_mode));
  if (!request.task_name.empty() && data.task() != request.task_name) {
    throw ConfigError({"--demos", 0, 0}, request.demos_path + " holds demonstrations of task '" + data.task() +
                                             "', not '" + request.task_name + "'");
  }
  std::unique_ptr<ChunkedPolicy> base;
  std::string base_dir;
  if (config.init == "base") {
    base_dir = StageBaseDir(request.base_dir, request.out_dir);
    base = LoadBasePolicy(base_dir);
  }
  // The config YAML is set by the constructor (from the config it resolves).
  const PolicyMetadata m =
      MakePolicyMetadata("difftop", "", request.obs_mode, data, request.task_name, request.task_config_yaml);
  auto policy = std::make_unique<DiffTopPolicy>(config, m, std::move(base), base_dir);
  TrainOptions options;
  options.label = "train difftop";
  options.out_dir = request.out_dir;
  options.progress = request.progress;
  options.resolved_config_yaml = RunConfigYaml("difftop", request, ToYaml(policy->config()));
  if (!request.out_dir.empty()) {
    MakeDirs(request.out_dir);
    WriteFileAtomic(request.out_dir + "/task.yaml", request.task_config_yaml);
  }
  const TrainSummary s = policy->Train(data, options);
  if (summary != nullptr) *summary = s;
  return policy;
}

}  // namespace difftop
