#pragma once
/// Evaluation of any Policy on held-out seeds of a task: one record per episode, JSON Lines output and a
/// summary with a 95% Wilson interval. `difftop eval` and the benchmark runner both use it.
///
///   std::unique_ptr<Policy> policy = Policies().Load(dir);   // apps/policies.h
///   const TaskConfig task = TaskConfigOfCheckpoint(dir);
///   const std::vector<uint64_t> seeds = EvalSeeds(task, std::nullopt, std::nullopt);   // the eval split
///   CheckSeedsDisjoint(seeds, task, ReadPolicyMetadata(...).train_seeds);
///   std::vector<EpisodeRecord> records = Evaluate(policy.get(), task, seeds, {});
///   WriteEpisodesJsonl("episodes.jsonl", records);
///   std::cout << FormatSummary(Summarize(records));
///
/// An episode: env.Reset(seed), policy.Reset(seed), then Act / Step until the env says done (the task's
/// horizon_steps, a task failure, an empty point cloud, or success held for stop_after_success_steps
/// when that is > 0). Execution of chunks is the policy's (ChunkedPolicy: receding horizon). A non-finite
/// action ends the episode as failed ("non-finite action"); an empty point cloud at reset fails it before
/// the first step. Failures are recorded, never thrown.
///
/// Determinism: everything in a record except ms_per_action (wall-clock time in Act) is a pure function
/// of (policy weights, task config, seed), so evaluating a checkpoint twice gives identical JSON lines
/// once "ms_per_action" is removed (tests/apps/evaluate_test.cc compares exactly that).
///
/// JSON line (one object per episode, keys in this order):
///   {"task", "policy", "obs", "seed", "success_once", "success_at_end", <metric>: value at the end,
///    "max_<metric>": maximum over the episode's steps (for each task metric, e.g. "lift_height_m"),
///    "steps", "ms_per_action", "numerical_failures", "failure": null or the reason}
/// Metrics that were never measured (failure at reset) are null.

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/json_io.h"
#include "learning/policy.h"
#include "learning/trainer.h"
#include "core/stats.h"
#include "core/yaml_io.h"
#include "envs/task_config.h"

namespace difftop {

struct EvalOptions {
  /// End an episode once success has held this many consecutive steps (0: run the whole horizon, so that
  /// success_at_end means "still holding at the end").
  int stop_after_success_steps = 0;
  bool progress = true;
  /// Progress-bar label.
  std::string label = "eval";
  /// Rollout videos: the first `video_episodes` episodes are also written to
  /// <video_dir>/seed_<seed>.mp4 (created), one frame after the reset and one after every step, from
  /// camera `video_camera` (empty: the task's first camera) at the task's control_hz. The frames are
  /// rendered separately (Env::RenderAll), so what the policy observes, and every record, is the same
  /// with or without videos.
  int video_episodes = 0;
  std::string video_dir;
  std::string video_camera;
};

struct EpisodeRecord {
  std::string task, policy, obs;
  uint64_t seed = 0;
  bool success_once = false;
  bool success_at_end = false;
  /// The task's metrics at the end of the episode and their maxima over its steps (NaN: not measured).
  std::map<std::string, double> metrics, max_metrics;
  int steps = 0;
  double ms_per_action = 0.0;
  int64_t numerical_failures = 0;
  std::string failure;  // empty: none
};

/// What counts as a successful episode: kSuccessOnce, the task's success condition held at some control
/// step (EpisodeRecord::success_once); kSuccessAtEnd, it held at the last step (success_at_end).
enum class SuccessMetric { kSuccessOnce, kSuccessAtEnd };
DIFFTOP_ENUM_NAMES(SuccessMetric, {SuccessMetric::kSuccessOnce, "success_once"},
                   {SuccessMetric::kSuccessAtEnd, "success_at_end"})
bool IsSuccess(const EpisodeRecord& record, SuccessMetric metric);

/// Runs one episode per seed, in order (see the file comment).
std::vector<EpisodeRecord> Evaluate(Policy* policy, const TaskConfig& task,
                                    const std::vector<uint64_t>& seeds, const EvalOptions& options = {});

/// The JSON line of a record and back (EpisodeFromJson throws nlohmann::json::exception naming a
/// missing key or a wrong type).
Json EpisodeToJson(const EpisodeRecord& record);
EpisodeRecord EpisodeFromJson(const Json& line);
/// Writes one line per record (atomically: the file appears complete or not at all).
void WriteEpisodesJsonl(const std::string& path, const std::vector<EpisodeRecord>& records);
/// DataError located at the line for a malformed file.
std::vector<EpisodeRecord> ReadEpisodesJsonl(const std::string& path);

struct EvalSummary {
  int episodes = 0;
  int successes_once = 0;
  int successes_at_end = 0;
  Interval success_once_ci;                    // 95% Wilson
  Interval success_at_end_ci;                  // 95% Wilson
  std::map<std::string, double> mean_metrics;  // over episodes where measured
  std::map<std::string, double> mean_max_metrics;
  double mean_ms_per_action = 0.0;
  int failed_episodes = 0;  // with a failure reason
  int64_t numerical_failures = 0;
  double success_rate() const { return episodes ? static_cast<double>(successes_once) / episodes : 0.0; }
  double success_at_end_rate() const {
    return episodes ? static_cast<double>(successes_at_end) / episodes : 0.0;
  }
};

EvalSummary Summarize(const std::vector<EpisodeRecord>& records);
/// Human-readable lines, e.g. "success 0.82 [0.69, 0.90] (41/50 episodes, 95% Wilson) ...".
std::string FormatSummary(const EvalSummary& summary);

/// The seed range an evaluation runs on (docs/protocol.md): kTest, the task's `eval` split, the only one
/// tables report; kValidation, the task's `validation` split, the only one anything may be tuned or
/// chosen on.
enum class EvalSplit { kTest, kValidation };
DIFFTOP_ENUM_NAMES(EvalSplit, {EvalSplit::kTest, "test"}, {EvalSplit::kValidation, "validation"})
/// task.eval for kTest, task.validation for kValidation.
const SplitConfig& SplitOf(const TaskConfig& task, EvalSplit split);

/// Seeds seed_start + 0 .. episodes - 1, by default the task's eval (test) split (eval.seed_start,
/// eval.episodes), or the given split's.
std::vector<uint64_t> EvalSeeds(const TaskConfig& task, std::optional<int64_t> seed_start,
                                std::optional<int> episodes);
std::vector<uint64_t> EvalSeeds(const TaskConfig& task, EvalSplit split, std::optional<int64_t> seed_start,
                                std::optional<int> episodes);
/// The gate of every evaluation made while training or to choose anything (a checkpoint, a learning
/// rate, a budget): ConfigError at `where` unless every seed is outside the task's demonstration and test
/// ranges (demos and eval). The in-training evaluation (ValidationSeeds) and the planner call it.
void CheckTuningSeeds(const std::vector<uint64_t>& seeds, const TaskConfig& task, const SourceLocation& where);

/// The seeds of the in-training evaluation: the first config.episodes seeds of the task's validation
/// range. ConfigError at `where` when that is more than the range holds, or (CheckTuningSeeds) when a
/// seed reaches the demonstration or test seeds.
std::vector<uint64_t> ValidationSeeds(const TaskConfig& task, const ValidationEvalConfig& config,
                                      const SourceLocation& where);
/// What the in-training evaluation logs of `records` (learning/trainer.h): the success rates and the
/// mean of every task metric at the end of the episode (over the episodes where it was measured; NaN
/// where none).
InTrainingEval InTrainingEvalOf(const std::vector<EpisodeRecord>& records);
/// TrainRequest::evaluate for the in-training evaluation of `difftop train` and the runner: the seeds are
/// ValidationSeeds (checked here, before any training), each call runs Evaluate(policy, task, seeds,
/// options) with the policy being trained (the same code as `difftop eval`) and returns InTrainingEvalOf.
std::function<InTrainingEval(Policy*, int64_t)> ValidationEvaluator(const TaskConfig& task,
                                                                    const ValidationEvalConfig& config,
                                                                    EvalOptions options, const SourceLocation& where);
/// ConfigError (at "--seed-start") if a seed is among the training seeds: the task's demonstration range
/// demos.seed_start .. + demos.episodes or `train_seeds` (the seeds of the demonstrations used).
void CheckSeedsDisjoint(const std::vector<uint64_t>& seeds, const TaskConfig& task,
                        const std::vector<uint64_t>& train_seeds);

/// The resolved task config stored in checkpoint directory `dir`, with the `task.` overrides of
/// `overrides` (--set, core/yaml_merge.h) applied.
TaskConfig TaskConfigOfCheckpoint(const std::string& dir, const std::vector<std::string>& overrides = {});

}  // namespace difftop
