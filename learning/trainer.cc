#include "learning/trainer.h"

#include <chrono>
#include <cstdio>
#include <fstream>
#include <stdexcept>

#include "learning/policy_checkpoint.h"
#include "core/atomic_file.h"
#include "core/errors.h"
#include "core/json_io.h"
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

struct TrainingSteps::State {
  State(const TrainConfig& c, const DemoDataset& d, TrainableModel* m)
      : config(c),
        data(d),
        model(m),
        root(c.seed),
        sampler(d.train_samples(), root.Fork(1)),
        aug(root.Fork(2)),
        theta(m->GetParameters()),
        adam(theta.size(), c.optimizer),
        grad(theta.size()) {
    if (c.use_ema) ema.emplace(theta, c.ema);
  }
  const TrainConfig& config;
  const DemoDataset& data;
  TrainableModel* model;
  const Rng root;
  EpochSampler sampler;
  Rng aug;
  nn::Vector<float> theta;
  nn::Adam<float> adam;
  std::optional<nn::Ema<float>> ema;
  nn::Vector<float> grad;
  DemoBatch batch;
  std::vector<SampleIndex> indices;
};

TrainingSteps::TrainingSteps(const TrainConfig& config, const DemoDataset& data, TrainableModel* model)
    : state_(std::make_unique<State>(config, data, model)) {}

TrainingSteps::~TrainingSteps() = default;

TrainingSteps::Result TrainingSteps::Step(int64_t step, const std::string& label) {
  State& s = *state_;
  s.sampler.Next(s.config.batch_size, &s.indices);
  s.data.FillBatch(s.indices, &s.batch, s.model->needs_next_obs());
  s.grad.setZero();
  Result r;
  r.lr = s.adam.current_lr();
  r.loss = s.model->Loss(s.batch, {true, &s.aug}, &s.grad);
  if (!std::isfinite(r.loss) || !nn::AllFinite(s.grad)) {
    throw std::runtime_error(label + ": the loss or its gradient is not finite at step " + std::to_string(step) +
                             " (loss " + Fmt(r.loss) + ", lr " + Fmt(r.lr) +
                             "); lower optimizer.lr or set optimizer.grad_clip_norm");
  }
  r.grad_norm = s.adam.Step(s.grad, &s.theta).grad_norm;
  s.model->SetParameters(s.theta);
  if (s.ema) s.ema->Update(s.theta);
  return r;
}

const nn::Vector<float>& TrainingSteps::theta() const { return state_->theta; }
const nn::Adam<float>& TrainingSteps::adam() const { return state_->adam; }
const nn::Ema<float>* TrainingSteps::ema() const { return state_->ema ? &*state_->ema : nullptr; }
const nn::Vector<float>& TrainingSteps::inference_weights() const {
  return state_->ema ? state_->ema->weights() : state_->theta;
}

namespace {

// One run of the training loop (see trainer.h); RunTraining is its steps in order. The model holds the
// training weights theta between steps and the inference weights (EMA's or theta) when it validates,
// saves, and at the end.
class TrainingRun {
 public:
  TrainingRun(const TrainConfig& config, const DemoDataset& data, TrainableModel* model, const TrainOptions& options)
      : config_(config),
        data_(data),
        model_(model),
        options_(options),
        write_(!options.out_dir.empty()),
        steps_(config, data, model),
        tensors_(model->parameter_tensors()),
        bar_(options.label, config.steps) {}

  TrainSummary Run() {
    start_ = std::chrono::steady_clock::now();
    OpenOutputs();
    try {
      Steps();
    } catch (...) {
      if (saved_) WriteLog();  // the directory is this run's: its log goes as far as the run got
      throw;
    }
    model_->SetParameters(inference_weights());
    summary_.steps = config_.steps;
    summary_.final_val_loss = last_val_;
    summary_.seconds = Elapsed();
    summary_.eval_seconds = eval_seconds_;
    if (options_.progress) bar_.Finish(Status(summary_.final_train_loss));
    return summary_;
  }

 private:
  // Every step, its validation and log line, the checkpoints (the last one included).
  void Steps() {
    for (int64_t step = 1; step <= config_.steps; ++step) {
      const bool last = step == config_.steps;
      const double loss = Step(step);
      const bool do_val = !data_.val_samples().empty() &&
                          (last || (config_.val_every > 0 && step % config_.val_every == 0));
      if (do_val) last_val_ = Validate();
      if (last || step % config_.log_every == 0) LogInterval(step, do_val);
      if (options_.evaluate_every > 0 && (last || step % options_.evaluate_every == 0)) EvaluatePolicy(step);
      if (!last && config_.checkpoint_every > 0 && step % config_.checkpoint_every == 0) Save(step);
      if (options_.progress) bar_.Update(step, Status(loss));
    }
    Save(config_.steps);
  }

  // The output directory, checked before the first step (nothing is written into it until the first
  // checkpoint: a run that fails before leaves an earlier run's files as they were).
  void OpenOutputs() {
    if (!write_) return;
    MakeDirs(options_.out_dir);
    CheckWritableDirectory(options_.out_dir, options_.out_dir);
  }

  void WriteLog() const { WriteFileAtomic(options_.out_dir + "/train_log.jsonl", log_text_); }

  // One optimizer step on the next batch (TrainingSteps); returns its loss.
  double Step(int64_t step) {
    const TrainingSteps::Result r = steps_.Step(step, options_.label);
    lr_ = r.lr;
    if (step == 1) summary_.first_loss = r.loss;
    for (const auto& [name, value] : model_->LastLossTerms()) term_sums_[name] += value;
    loss_sum_ += r.loss;
    norm_sum_ += r.grad_norm;
    ++interval_;
    return r.loss;
  }

  // The mean validation loss with the inference weights.
  double Validate() {
    model_->SetParameters(inference_weights());
    const double v = EvaluateLoss(data_, data_.val_samples(), config_.batch_size, model_);
    model_->SetParameters(steps_.theta());
    return v;
  }

  double Elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

  // The in-training evaluation of `step` with the inference weights (options.evaluate) and its log line.
  void EvaluatePolicy(int64_t step) {
    const double wall_s = Elapsed();
    model_->SetParameters(inference_weights());
    const InTrainingEval e = options_.evaluate(step);
    model_->SetParameters(steps_.theta());
    const double eval_s = Elapsed() - wall_s;
    summary_.evaluations.emplace_back(step, e);
    if (write_) {
      Json line;
      line["step"] = step;
      Json& v = line["validation_eval"];
      v["episodes"] = e.episodes;
      v["success_once"] = e.success_once;
      v["success_at_end"] = e.success_at_end;
      v["metrics"] = Json::object();
      for (const auto& [name, value] : e.metrics) v["metrics"][name] = value;
      line["train_s"] = wall_s - eval_seconds_;
      line["wall_s"] = wall_s;
      line["eval_s"] = eval_s;
      log_text_ += DumpJson(line) + "\n";
    }
    eval_seconds_ += eval_s;
  }

  // One train_log.jsonl line: the means since the previous line.
  void LogInterval(int64_t step, bool with_val) {
    const double n = static_cast<double>(interval_);
    summary_.final_train_loss = loss_sum_ / n;
    if (write_) {
      Json line;
      line["step"] = step;
      line["train_loss"] = loss_sum_ / n;
      if (with_val) line["val_loss"] = last_val_;
      line["lr"] = lr_;
      line["grad_norm"] = norm_sum_ / n;
      for (const auto& [name, sum] : term_sums_) line["loss_" + name] = sum / n;
      log_text_ += DumpJson(line) + "\n";
    }
    loss_sum_ = norm_sum_ = 0.0;
    term_sums_.clear();
    interval_ = 0;
  }

  // checkpoint.h5: the model with its inference weights, and the training state; before it is renamed
  // into place, the files beside it (config.yaml, options.files, train_log.jsonl), each atomically.
  void Save(int64_t step) {
    if (!write_) return;
    CheckpointWriter w(CheckpointPath(options_.out_dir));
    model_->SetParameters(inference_weights());
    model_->WriteCheckpoint(&w);
    model_->SetParameters(steps_.theta());
    w.SetMetadata("train_step", std::to_string(step));
    w.WriteAdam("train", tensors_, steps_.adam());
    if (steps_.ema() != nullptr) {
      w.WriteEma("train", tensors_, *steps_.ema());
      w.WriteParameters("train_weights", tensors_, steps_.theta());
    }
    if (!saved_) {
      if (!options_.resolved_config_yaml.empty()) {
        WriteFileAtomic(options_.out_dir + "/config.yaml", options_.resolved_config_yaml);
      }
      for (const auto& [name, contents] : options_.files) WriteFileAtomic(options_.out_dir + "/" + name, contents);
    }
    WriteLog();
    w.Commit();
    saved_ = true;
  }

  const nn::Vector<float>& inference_weights() const { return steps_.inference_weights(); }

  std::string Status(double loss) const {
    std::string status = "loss " + Fmt(loss);
    if (std::isfinite(last_val_)) status += " val " + Fmt(last_val_);
    return status;
  }

  const TrainConfig& config_;
  const DemoDataset& data_;
  TrainableModel* model_;
  const TrainOptions& options_;
  const bool write_;
  TrainingSteps steps_;
  const std::vector<nn::ParameterTensor> tensors_;
  std::string log_text_;  // train_log.jsonl so far
  bool saved_ = false;    // a checkpoint of this run is in out_dir
  ProgressBar bar_;
  TrainSummary summary_;
  double lr_ = 0.0, loss_sum_ = 0.0, norm_sum_ = 0.0;
  double last_val_ = std::numeric_limits<double>::quiet_NaN();
  std::chrono::steady_clock::time_point start_;
  double eval_seconds_ = 0.0;  // in-training evaluations so far
  std::map<std::string, double> term_sums_;
  int64_t interval_ = 0;
};

}  // namespace

TrainSummary RunTraining(const TrainConfig& config, const DemoDataset& data, TrainableModel* model,
                         const TrainOptions& options) {
  if (data.train_samples().empty()) throw std::invalid_argument("RunTraining: the train split has no samples");
  if (options.evaluate_every < 0 || (options.evaluate_every > 0 && !options.evaluate)) {
    throw std::invalid_argument("RunTraining: evaluate_every must be >= 0, and > 0 needs an evaluate callback");
  }
  return TrainingRun(config, data, model, options).Run();
}

void SaveModelCheckpoint(const TrainableModel& model, const std::string& dir) {
  MakeDirs(dir);
  CheckpointWriter w(CheckpointPath(dir));
  model.WriteCheckpoint(&w);
  w.Commit();
}

}  // namespace difftop
