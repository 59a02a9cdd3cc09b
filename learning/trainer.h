#pragma once
/// The training loop every learned policy reuses: the policy supplies "loss and gradient on a batch";
/// the loop does batch sampling, the optimizer, its schedule and clipping, the EMA of the weights,
/// validation, checkpoints, the log and the progress bar.
///
///   class MyPolicy : public LearnedPolicy { ... };   // learning/learned_policy.h: a TrainableModel
///   TrainOptions run;
///   run.label = "train my";  run.out_dir = "runs/my_lift";  run.resolved_config_yaml = ...;
///   TrainSummary s = RunTraining(config.train, dataset, &policy, run);
///
/// Each step: draw batch_size train samples, FillBatch (with next observations when the model asks),
/// grad = 0, loss = model.Loss(batch, {training = true, rng}, &grad), Adam.Step(grad, theta) (clipping and
/// schedule per TrainConfig::optimizer), model.SetParameters(theta), EMA update (when use_ema).
///
/// Weights. The loop owns the training weights theta (the model's GetParameters() at the start). The
/// INFERENCE weights are the EMA's when use_ema, else theta; validation and checkpoints use them, and on
/// return the model holds them, so the trained policy in memory acts exactly as the one loaded from its
/// checkpoint.
///
/// Sampling and determinism. Batches come from shuffled epochs of DemoDataset::train_samples()
/// (Fisher-Yates with Rng(seed).Fork(1); an epoch's remainder continues into the next epoch's
/// permutation); augmentation and dropout draw from Rng(seed).Fork(2); the model initializes its networks
/// itself (from Rng(seed) by convention). All math is single-threaded, so a run is a pure function of
/// (config, data, seed): the same seed gives bit-identical weights, log and checkpoint tensors.
///
/// Validation: the mean per-sample loss over every validation sample (batches of batch_size, training =
/// false), every val_every steps and at the end; skipped when the split is empty.
///
/// Files in options.out_dir (created; nothing is written when it is empty), see
/// learning/policy_checkpoint.h: config.yaml (options.resolved_config_yaml) and options.files,
/// train_log.jsonl (one line per logged step: {"step", "train_loss" (mean since the previous line),
/// "val_loss" (when computed), "lr", "grad_norm" (mean before clipping)}, and one line per in-training
/// evaluation, see below), checkpoint.h5 every
/// checkpoint_every steps and at the end (one file: the checkpoint rule is "last"). Every file is
/// replaced atomically (core/atomic_file.h), and nothing is written before the first checkpoint: the
/// files beside it are written just before it is renamed into place (the log as far as it goes), so a
/// run that fails or is killed before its first checkpoint leaves the directory (an earlier run's
/// checkpoint, config and log) untouched.
/// The checkpoint holds what model.WriteCheckpoint writes (with the inference weights set) plus the
/// training state: /metadata/train_step, /optimizers/train (Adam moments of theta, named like
/// parameter_tensors()), and with EMA /ema/train and /networks/train_weights (theta).
///
/// In-training evaluation (docs/protocol.md rule 2): with options.evaluate_every = k > 0, at every step
/// s with s % k == 0 and at the last step, after that step's validation and log line, the loop calls
/// options.evaluate(s) with the model holding its inference weights (so the evaluation at the last step
/// evaluates exactly the final checkpoint's policy) and appends the line
///   {"step": s, "validation_eval": {"episodes", "success_once", "success_at_end", "metrics": {<name>:
///    mean}}, "train_s": training time so far excluding every in-training evaluation, "wall_s": time
///    since the start including the earlier evaluations, "eval_s": this evaluation's time}
/// The loop knows no environment: the caller's callback rolls the policy out (apps/evaluate.h:
/// ValidationEvaluator). It cannot consume the loop's random streams (they live inside the loop), so a
/// run with and without it gives bit-identical weights, provided the callback leaves the model's
/// parameters as it found them (tests/apps/validation_eval_test.cc checks it for every chunked policy).
/// The three time fields are the only non-deterministic ones of the file.
///
/// Failure: a non-finite loss or gradient stops training with std::runtime_error naming the step and the
/// learning rate; checkpoints written before (checkpoint_every) stay on disk, and then the log holds every
/// line up to the last interval.

#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/checkpoint.h"
#include "core/dataset.h"
#include "core/limits.h"
#include "core/nn/optim.h"
#include "core/yaml_io.h"

namespace difftop {

struct TrainConfig {
  int64_t steps = 2000;
  int batch_size = 64;
  nn::AdamConfig optimizer;
  /// Act (and validate) with the EMA of the weights (Diffusion Policy's EMAModel).
  bool use_ema = false;
  nn::EmaConfig ema;
  int64_t log_every = 50;
  /// Validation every this many steps (0: only at the end).
  int64_t val_every = 500;
  /// Checkpoint every this many steps (0: only at the end).
  int64_t checkpoint_every = 0;
  /// Seeds the networks' initialization, batch sampling, augmentation and the train / validation split.
  uint64_t seed = 0;
  /// Fraction of demonstration episodes held out for validation.
  double val_fraction = 0.1;

  template <class A>
  void Serialize(A* a) {
    a->Visit("steps", &steps, Constraint::Range(1, limits::kMaxTrainSteps));
    a->Visit("batch_size", &batch_size, Constraint::Range(1, limits::kMaxBatch));
    a->Visit("optimizer", &optimizer);
    a->Visit("use_ema", &use_ema);
    a->Visit("ema", &ema);
    a->Visit("log_every", &log_every, Constraint::Range(1, limits::kMaxTrainSteps));
    a->Visit("val_every", &val_every, Constraint::Range(0, limits::kMaxTrainSteps));
    a->Visit("checkpoint_every", &checkpoint_every, Constraint::Range(0, limits::kMaxTrainSteps));
    a->Visit("seed", &seed);
    a->Visit("val_fraction", &val_fraction, Constraint::Range(0.0, 0.9));
    const nn::LrScheduleConfig& s = optimizer.schedule;
    a->Require(s.kind != nn::LrScheduleKind::kCosine || s.min_lr_ratio > 0.0 || s.total_steps >= steps,
               "optimizer.schedule.total_steps (" + std::to_string(s.total_steps) + ") < steps (" +
                   std::to_string(steps) +
                   "): the cosine schedule would reach a zero learning rate before training ends; set "
                   "total_steps to steps (or min_lr_ratio > 0)");
  }
};

/// What a policy gives the training loop. The flat parameter vector is the concatenation the model
/// chooses (e.g. [encoder; head]); gradients use the same layout.
class TrainableModel {
 public:
  virtual ~TrainableModel() = default;
  /// Names and offsets of the flat vector's tensors (e.g. "encoder.0.weight"), for the optimizer state in
  /// checkpoints.
  virtual std::vector<nn::ParameterTensor> parameter_tensors() const = 0;
  virtual nn::Vector<float> GetParameters() const = 0;
  virtual void SetParameters(const nn::Vector<float>& theta) = 0;
  /// Whether Loss needs DemoBatch::next_obs (DiffTOP's latent dynamics).
  virtual bool needs_next_obs() const { return false; }
  /// Mean loss per sample of the batch; ACCUMULATES its gradient w.r.t. the flat parameters into *grad
  /// when grad is not null. ctx.training: augmentation / dropout on, drawn from ctx.rng.
  virtual double Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) = 0;
  /// Named terms of the last Loss call (e.g. {"bc": .., "dyn": ..}), averaged per log interval into
  /// train_log.jsonl as "loss_<name>". Default: none.
  virtual std::map<std::string, double> LastLossTerms() const { return {}; }
  /// Writes what the policy needs to act (networks with the current parameters, normalizers, metadata).
  virtual void WriteCheckpoint(CheckpointWriter* writer) const = 0;
};

/// Writes <dir>/checkpoint.h5 (dir created) with what model.WriteCheckpoint writes: the body of every
/// trainable policy's Save (a base policy, if any, is the policy's own business).
void SaveModelCheckpoint(const TrainableModel& model, const std::string& dir);

/// What an in-training evaluation measured (TrainOptions::evaluate): rates over `episodes` episodes and
/// the mean of every task metric at the end of the episode.
struct InTrainingEval {
  int episodes = 0;
  double success_once = 0.0;
  double success_at_end = 0.0;
  std::map<std::string, double> metrics;
};

/// `validation_eval` of a suite entry (apps/suite.h) or of `difftop train`: evaluate every `every_steps`
/// steps and at the last step (0: never) on the first `episodes` seeds of the task's validation range.
struct ValidationEvalConfig {
  int64_t every_steps = 0;
  int episodes = 10;
  SourceLocation where;  // where it was written (not serialized)

  bool enabled() const { return every_steps > 0; }
  template <class A>
  void Serialize(A* a) {
    a->Location(&where);
    a->Visit("every_steps", &every_steps, Constraint::Range(0, limits::kMaxTrainSteps));
    a->Visit("episodes", &episodes, Constraint::Range(1, limits::kMaxEpisodes));
  }
};

struct TrainOptions {
  /// Progress-bar label, e.g. "train bc".
  std::string label = "train";
  /// Output directory; empty: write nothing (tests).
  std::string out_dir;
  /// Written to <out_dir>/config.yaml with the first checkpoint.
  std::string resolved_config_yaml;
  /// Other files written into out_dir with the first checkpoint: name -> contents (e.g. task.yaml).
  std::map<std::string, std::string> files;
  bool progress = true;
  /// In-training evaluation (see the file comment): every this many steps and at the last one; 0: none.
  int64_t evaluate_every = 0;
  /// Called with the step; required when evaluate_every > 0 (std::invalid_argument otherwise).
  std::function<InTrainingEval(int64_t step)> evaluate;
};

struct TrainSummary {
  int64_t steps = 0;
  double first_loss = std::numeric_limits<double>::quiet_NaN();        // train loss of step 1
  double final_train_loss = std::numeric_limits<double>::quiet_NaN();  // mean over the last log interval
  double final_val_loss = std::numeric_limits<double>::quiet_NaN();    // NaN without a validation split
  double seconds = 0.0;                                                // wall-clock (reported, never used)
  double eval_seconds = 0.0;  // of `seconds`, the in-training evaluations' (TrainOptions::evaluate)
  /// The in-training evaluations, in step order (step, what it measured).
  std::vector<std::pair<int64_t, InTrainingEval>> evaluations;
};

/// The optimizer steps of RunTraining, one at a time: RunTraining is a TrainingSteps plus validation,
/// the log and the checkpoints, so a benchmark that times Step() times exactly the loop's step.
///
///   TrainingSteps steps(config.train, data, &policy);   // theta = policy.GetParameters(), Adam, EMA
///   for (int64_t i = 1; i <= n; ++i) steps.Step(i, "train bc");
///
/// Step(step): the next batch_size samples of the shuffled epochs, FillBatch (with next observations
/// when the model asks), grad = 0, loss = model.Loss(batch, {training = true, rng}, &grad),
/// Adam.Step(grad, theta), model.SetParameters(theta), EMA update (when use_ema). Sampling and
/// augmentation draw from Rng(seed).Fork(1) and Fork(2) as the file comment says. A non-finite loss or
/// gradient throws std::runtime_error starting with `label` and naming the step and the learning rate.
/// config, data and model are held by reference: they must outlive this object.
class TrainingSteps {
 public:
  struct Result {
    double loss = 0.0;
    double lr = 0.0;         // the learning rate the step used
    double grad_norm = 0.0;  // before clipping
  };
  TrainingSteps(const TrainConfig& config, const DemoDataset& data, TrainableModel* model);
  ~TrainingSteps();
  TrainingSteps(const TrainingSteps&) = delete;
  TrainingSteps& operator=(const TrainingSteps&) = delete;

  Result Step(int64_t step, const std::string& label);

  /// The training weights, the optimizer and the EMA (nullptr without use_ema).
  const nn::Vector<float>& theta() const;
  const nn::Adam<float>& adam() const;
  const nn::Ema<float>* ema() const;
  /// The EMA's weights when use_ema, else theta.
  const nn::Vector<float>& inference_weights() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

/// Runs config.steps steps (see the file comment). The dataset's split must be the one the model's
/// normalizers were fitted on (the caller builds both).
TrainSummary RunTraining(const TrainConfig& config, const DemoDataset& data, TrainableModel* model,
                         const TrainOptions& options);

/// Mean per-sample loss of `model` over `samples` (batches of batch_size, evaluation mode).
double EvaluateLoss(const DemoDataset& data, const std::vector<SampleIndex>& samples, int batch_size,
                    TrainableModel* model);

}  // namespace difftop
