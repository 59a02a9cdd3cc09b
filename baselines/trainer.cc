#include "baselines/trainer.h"

#include <chrono>
#include <cstdio>
#include <fstream>
#include <stdexcept>

#include "baselines/policy_checkpoint.h"
#include "core/errors.h"
#include "core/json.h"
#include "core/paths.h"
#include "core/progress.h"

namespace difftop {
namespace {

// Shuffled epochs over the train samples.
class EpochSampler {
 public:
  EpochSampler(const std::vector<SampleIndex>& samples, Rng rng) : samples_(samples), rng_(rng) { Shuffle(); }
  void Next(int batch_size, std::vector<SampleIndex>* out) {
    out->clear();
    while (static_cast<int>(out->size()) < batch_size) {
      if (next_ == order_.size()) Shuffle();
      out->push_back(samples_[order_[next_++]]);
    }
  }

 private:
  void Shuffle() {
    order_.resize(samples_.size());
    for (std::size_t i = 0; i < order_.size(); ++i) order_[i] = i;
    for (std::size_t i = order_.size(); i-- > 1;) std::swap(order_[i], order_[rng_.UniformInt(i + 1)]);
    next_ = 0;
  }
  const std::vector<SampleIndex>& samples_;
  Rng rng_;
  std::vector<std::size_t> order_;
  std::size_t next_ = 0;
};

std::string Fmt(double x) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.4g", x);
  return buf;
}

}  // namespace

std::string DefaultPolicyConfigPath(const std::string& kind) {
  return RepoRoot() + "/baselines/configs/" + kind + ".yaml";
}

void ApplyTrainOverrides(const TrainRequest& request, TrainConfig* train) {
  if (request.seed) train->seed = *request.seed;
  if (request.steps) {
    if (*request.steps < 1) throw ConfigError({"--steps", 0, 0}, "--steps must be positive");
    train->steps = *request.steps;
    nn::LrScheduleConfig& s = train->optimizer.schedule;
    if (s.kind == nn::LrScheduleKind::kCosine) {
      s.total_steps = train->steps;
      s.warmup_steps = std::min(s.warmup_steps, train->steps - 1);
    }
  }
}

std::string RunConfigYaml(const std::string& policy_kind, const TrainRequest& request,
                          const std::string& policy_config_yaml) {
  YAML::Node node(YAML::NodeType::Map);
  node["policy"] = policy_kind;
  node["obs"] = request.obs_mode;
  node["task"] = request.task_name;
  node["demos"] = request.demos_path;
  node["config"] = YAML::Load(policy_config_yaml);
  return "# difftop train: the resolved run config (the task's is in task.yaml)\n" + EmitYaml(node) + "\n";
}

double EvaluateLoss(const DemoDataset& data, const std::vector<SampleIndex>& samples, int batch_size,
                    TrainableModel* model) {
  if (samples.empty()) return std::numeric_limits<double>::quiet_NaN();
  DemoBatch batch;
  double sum = 0.0;
  for (std::size_t start = 0; start < samples.size(); start += batch_size) {
    const std::size_t n = std::min<std::size_t>(batch_size, samples.size() - start);
    data.FillBatch(std::span(samples).subspan(start, n), &batch, model->needs_next_obs());
    sum += model->Loss(batch, {}, nullptr) * static_cast<double>(n);
  }
  return sum / static_cast<double>(samples.size());
}

TrainSummary RunTraining(const TrainConfig& config, const DemoDataset& data, TrainableModel* model,
                         const TrainOptions& options) {
  if (data.train_samples().empty())
    throw std::invalid_argument("RunTraining: the train split has no samples");
  const auto start = std::chrono::steady_clock::now();
  const bool write = !options.out_dir.empty();
  std::ofstream log;
  if (write) {
    MakeDirs(options.out_dir);
    if (!options.resolved_config_yaml.empty()) {
      WriteFileAtomic(options.out_dir + "/config.yaml", options.resolved_config_yaml);
    }
    log.open(options.out_dir + "/train_log.jsonl", std::ios::trunc);
    if (!log)
      throw ConfigError({options.out_dir + "/train_log.jsonl", 0, 0}, "cannot write the training log");
  }
  const Rng root(config.seed);
  EpochSampler sampler(data.train_samples(), root.Fork(1));
  Rng aug = root.Fork(2);
  nn::Vector<float> theta = model->GetParameters();
  const std::vector<nn::ParameterTensor> tensors = model->parameter_tensors();
  nn::Adam<float> adam(theta.size(), config.optimizer);
  std::optional<nn::Ema<float>> ema;
  if (config.use_ema) ema.emplace(theta, config.ema);
  nn::Vector<float> grad(theta.size());
  DemoBatch batch;
  std::vector<SampleIndex> indices;
  TrainSummary summary;
  const bool has_val = !data.val_samples().empty();

  auto inference_weights = [&]() -> const nn::Vector<float>& { return ema ? ema->weights() : theta; };
  auto validate = [&] {
    model->SetParameters(inference_weights());
    const double v = EvaluateLoss(data, data.val_samples(), config.batch_size, model);
    model->SetParameters(theta);
    return v;
  };
  auto save = [&](int64_t step) {
    if (!write) return;
    CheckpointWriter w(CheckpointPath(options.out_dir));
    model->SetParameters(inference_weights());
    model->WriteCheckpoint(&w);
    model->SetParameters(theta);
    w.SetMetadata("train_step", std::to_string(step));
    w.WriteAdam("train", tensors, adam);
    if (ema) {
      w.WriteEma("train", tensors, *ema);
      w.WriteParameters("train_weights", tensors, theta);
    }
    w.Commit();
  };

  ProgressBar bar(options.label, config.steps);
  double loss_sum = 0.0, norm_sum = 0.0, last_val = std::numeric_limits<double>::quiet_NaN();
  std::map<std::string, double> term_sums;
  int64_t interval = 0;
  for (int64_t step = 1; step <= config.steps; ++step) {
    sampler.Next(config.batch_size, &indices);
    data.FillBatch(indices, &batch, model->needs_next_obs());
    grad.setZero();
    const double lr = adam.current_lr();
    const double loss = model->Loss(batch, {true, &aug}, &grad);
    if (!std::isfinite(loss) || !nn::AllFinite(grad)) {
      throw std::runtime_error(options.label + ": the loss or its gradient is not finite at step " +
                               std::to_string(step) + " (loss " + Fmt(loss) + ", lr " + Fmt(lr) +
                               "); lower optimizer.lr or set optimizer.grad_clip_norm");
    }
    const nn::AdamStepInfo info = adam.Step(grad, &theta);
    model->SetParameters(theta);
    if (ema) ema->Update(theta);
    if (step == 1) summary.first_loss = loss;
    for (const auto& [name, value] : model->LastLossTerms()) term_sums[name] += value;
    loss_sum += loss;
    norm_sum += info.grad_norm;
    ++interval;
    const bool last = step == config.steps;
    const bool do_val = has_val && (last || (config.val_every > 0 && step % config.val_every == 0));
    if (do_val) last_val = validate();
    if (last || step % config.log_every == 0) {
      const double mean_loss = loss_sum / static_cast<double>(interval);
      summary.final_train_loss = mean_loss;
      if (write) {
        Json line = Json::Object();
        line.Set("step", step).Set("train_loss", mean_loss);
        if (do_val) line.Set("val_loss", last_val);
        line.Set("lr", lr).Set("grad_norm", norm_sum / static_cast<double>(interval));
        for (const auto& [name, sum] : term_sums) line.Set("loss_" + name, sum / static_cast<double>(interval));
        log << line.Dump() << "\n";
        log.flush();
      }
      loss_sum = norm_sum = 0.0;
      term_sums.clear();
      interval = 0;
    }
    if (!last && config.checkpoint_every > 0 && step % config.checkpoint_every == 0) save(step);
    if (options.progress) {
      std::string status = "loss " + Fmt(loss);
      if (std::isfinite(last_val)) status += " val " + Fmt(last_val);
      bar.Update(step, status);
    }
  }
  save(config.steps);
  model->SetParameters(inference_weights());
  summary.steps = config.steps;
  summary.final_val_loss = last_val;
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (options.progress) {
    std::string status = "loss " + Fmt(summary.final_train_loss);
    if (std::isfinite(last_val)) status += " val " + Fmt(last_val);
    bar.Finish(status);
  }
  return summary;
}

nn::Vector<float> ConcatParameters(std::initializer_list<Eigen::Ref<const nn::Vector<float>>> parts) {
  nn::Index n = 0;
  for (const auto& p : parts) n += p.size();
  nn::Vector<float> theta(n);
  nn::Index offset = 0;
  for (const auto& p : parts) {
    theta.segment(offset, p.size()) = p;
    offset += p.size();
  }
  return theta;
}

ParameterSlices::ParameterSlices(const nn::Vector<float>& theta, std::initializer_list<nn::Index> sizes,
                                 const std::string& who)
    : theta_(theta), sizes_(sizes) {
  nn::Index n = 0;
  for (nn::Index size : sizes_) {
    offsets_.push_back(n);
    n += size;
  }
  if (theta.size() != n) {
    throw std::invalid_argument(who + ": expected " + std::to_string(n) + " values, got " +
                                std::to_string(theta.size()));
  }
}

void SaveModelCheckpoint(const TrainableModel& model, const std::string& dir) {
  MakeDirs(dir);
  CheckpointWriter w(CheckpointPath(dir));
  model.WriteCheckpoint(&w);
  w.Commit();
}

}  // namespace difftop
