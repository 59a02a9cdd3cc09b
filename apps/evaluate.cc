#include "apps/evaluate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <set>

#include "learning/policy_checkpoint.h"
#include "core/atomic_file.h"
#include "core/errors.h"
#include "core/format.h"
#include "core/paths.h"
#include "core/progress.h"
#include "envs/env.h"
#include "perception/video.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

// The camera of the rollout videos: options.video_camera, or the task's first camera.
const CameraConfig& VideoCamera(const TaskConfig& task, const EvalOptions& options) {
  for (const CameraConfig& c : task.cameras) {
    if (options.video_camera.empty() || c.name == options.video_camera) return c;
  }
  throw ConfigError({task.source_file}, "video camera '" + options.video_camera +
                                            "' is not a camera of task '" + task.name + "'");
}

// One episode from `seed` (see the file comment); with `video_camera`, its frames go to
// <video_dir>/seed_<seed>.mp4.
EpisodeRecord RunEpisode(Env* env, Policy* policy, const TaskConfig& task, uint64_t seed,
                         const EvalOptions& options, const CameraConfig* video_camera) {
  EpisodeRecord r;
  r.task = task.name;
  r.policy = policy->kind();
  r.obs = policy->observation_mode();
  r.seed = seed;
  for (const std::string& m : task.metrics) r.metrics[m] = r.max_metrics[m] = kNaN;
  Observation obs = env->Reset(seed);
  policy->Reset(seed);
  std::unique_ptr<VideoWriter> video;
  if (video_camera != nullptr) {
    video = std::make_unique<VideoWriter>(options.video_dir + "/seed_" + std::to_string(seed) + ".mp4",
                                          video_camera->width, video_camera->height, task.control_hz);
  }
  auto frame = [&] {
    if (!video) return;
    for (const CameraImage& v : env->RenderAll()) {
      if (v.name == video_camera->name) video->Write(v);
    }
  };
  frame();
  const int64_t failures_before = policy->stats().numerical_failures;
  double act_seconds = 0.0;
  if (policy->observation_mode() == "pointcloud" && obs.points.cols() == 0)
    r.failure = "empty point cloud at reset";
  while (r.failure.empty()) {
    const auto t0 = std::chrono::steady_clock::now();
    const Eigen::VectorXf action = policy->Act(obs);
    act_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!action.allFinite()) {
      r.failure = "non-finite action";
      break;
    }
    StepResult step = env->Step(action);
    ++r.steps;
    frame();
    r.success_once = step.info.success_once;
    r.success_at_end = step.info.success;
    for (const auto& [name, value] : step.info.metrics) {
      if (!r.metrics.count(name)) continue;
      r.metrics[name] = value;
      double& best = r.max_metrics[name];
      best = std::isnan(best) ? value : std::max(best, value);
    }
    if (!step.info.failure.empty()) r.failure = step.info.failure;
    if (step.done) break;
    obs = std::move(step.observation);
  }
  r.ms_per_action = r.steps > 0 ? 1e3 * act_seconds / r.steps : 0.0;
  r.numerical_failures = policy->stats().numerical_failures - failures_before;
  return r;
}

}  // namespace

bool IsSuccess(const EpisodeRecord& record, SuccessMetric metric) {
  return metric == SuccessMetric::kSuccessOnce ? record.success_once : record.success_at_end;
}

std::vector<EpisodeRecord> Evaluate(Policy* policy, const TaskConfig& task,
                                    const std::vector<uint64_t>& seeds, const EvalOptions& options) {
  EnvOptions env_options;
  env_options.observations = {policy->observation_mode()};
  env_options.stop_after_success_steps = options.stop_after_success_steps;
  Env env(MakeTask(task), env_options);
  const CameraConfig* video_camera = nullptr;
  if (options.video_episodes > 0) {
    video_camera = &VideoCamera(task, options);
    MakeDirs(options.video_dir);
  }
  std::vector<EpisodeRecord> records;
  ProgressBar bar(options.label, static_cast<int64_t>(seeds.size()));
  int successes = 0;
  for (std::size_t i = 0; i < seeds.size(); ++i) {
    const bool with_video = static_cast<int>(i) < options.video_episodes;
    records.push_back(RunEpisode(&env, policy, task, seeds[i], options, with_video ? video_camera : nullptr));
    successes += records.back().success_once ? 1 : 0;
    if (options.progress) {
      bar.Update(static_cast<int64_t>(i + 1),
                 "success " + std::to_string(successes) + "/" + std::to_string(i + 1));
    }
  }
  if (options.progress)
    bar.Finish("success " + std::to_string(successes) + "/" + std::to_string(seeds.size()));
  return records;
}

Json EpisodeToJson(const EpisodeRecord& r) {
  Json j;
  j["task"] = r.task;
  j["policy"] = r.policy;
  j["obs"] = r.obs;
  j["seed"] = r.seed;
  j["success_once"] = r.success_once;
  j["success_at_end"] = r.success_at_end;
  for (const auto& [name, value] : r.metrics) j[name] = value;
  for (const auto& [name, value] : r.max_metrics) j["max_" + name] = value;
  j["steps"] = r.steps;
  j["ms_per_action"] = r.ms_per_action;
  j["numerical_failures"] = r.numerical_failures;
  j["failure"] = StringOrNull(r.failure);
  return j;
}

EpisodeRecord EpisodeFromJson(const Json& j) {
  static const std::set<std::string> fixed = {"task",   "policy",        "obs",
                                              "seed",   "success_once",  "success_at_end",
                                              "steps",  "ms_per_action", "numerical_failures",
                                              "failure"};
  EpisodeRecord r;
  r.task = j.at("task").get<std::string>();
  r.policy = j.at("policy").get<std::string>();
  r.obs = j.at("obs").get<std::string>();
  r.seed = j.at("seed").get<uint64_t>();
  r.success_once = j.at("success_once").get<bool>();
  r.success_at_end = j.at("success_at_end").get<bool>();
  r.steps = j.at("steps").get<int>();
  r.ms_per_action = j.at("ms_per_action").get<double>();
  r.numerical_failures = j.at("numerical_failures").get<int64_t>();
  r.failure = StringOrEmpty(j.at("failure"));
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (fixed.count(it.key())) continue;
    const double v = NumberOrNaN(it.value());
    if (it.key().rfind("max_", 0) == 0) {
      r.max_metrics[it.key().substr(4)] = v;
    } else {
      r.metrics[it.key()] = v;
    }
  }
  return r;
}

void WriteEpisodesJsonl(const std::string& path, const std::vector<EpisodeRecord>& records) {
  std::string text;
  for (const EpisodeRecord& r : records) text += DumpJson(EpisodeToJson(r)) + "\n";
  WriteFileAtomic(path, text);
}

std::vector<EpisodeRecord> ReadEpisodesJsonl(const std::string& path) {
  return ReadJsonLinesAs<EpisodeRecord>(path, "an episode record", EpisodeFromJson);
}

EvalSummary Summarize(const std::vector<EpisodeRecord>& records) {
  EvalSummary s;
  s.episodes = static_cast<int>(records.size());
  std::map<std::string, std::vector<double>> metrics, max_metrics;
  std::vector<double> ms;
  for (const EpisodeRecord& r : records) {
    s.successes_once += r.success_once ? 1 : 0;
    s.successes_at_end += r.success_at_end ? 1 : 0;
    s.failed_episodes += r.failure.empty() ? 0 : 1;
    s.numerical_failures += r.numerical_failures;
    if (r.steps > 0) ms.push_back(r.ms_per_action);
    for (const auto& [k, v] : r.metrics) {
      if (!std::isnan(v)) metrics[k].push_back(v);
    }
    for (const auto& [k, v] : r.max_metrics) {
      if (!std::isnan(v)) max_metrics[k].push_back(v);
    }
  }
  s.success_once_ci = WilsonInterval(s.successes_once, s.episodes);
  s.success_at_end_ci = WilsonInterval(s.successes_at_end, s.episodes);
  for (const auto& [k, v] : metrics) s.mean_metrics[k] = Mean(v);
  for (const auto& [k, v] : max_metrics) s.mean_max_metrics[k] = Mean(v);
  s.mean_ms_per_action = ms.empty() ? 0.0 : Mean(ms);
  return s;
}

std::string FormatSummary(const EvalSummary& s) {
  auto rate = [&](int k) {
    return FormatSuccess(k, s.episodes) + " (" + std::to_string(k) + "/" + std::to_string(s.episodes) +
           " episodes, 95% Wilson)";
  };
  std::string out = "success        " + rate(s.successes_once) + "\n";
  out += "success at end " + rate(s.successes_at_end) + "\n";
  for (const auto& [k, v] : s.mean_metrics) {
    out += "mean " + k + " " + FormatFixed(v, 4);
    if (s.mean_max_metrics.count(k))
      out += " (mean max over the episode " + FormatFixed(s.mean_max_metrics.at(k), 4) + ")";
    out += "\n";
  }
  out += "ms per action  " + FormatFixed(s.mean_ms_per_action, 3) + " (mean over episodes)\n";
  if (s.failed_episodes > 0 || s.numerical_failures > 0) {
    out += "failures       " + std::to_string(s.failed_episodes) + " episodes ended by a failure, " +
           std::to_string(s.numerical_failures) + " numerical failures in the policy\n";
  }
  return out;
}

std::vector<uint64_t> EvalSeeds(const TaskConfig& task, std::optional<int64_t> seed_start,
                                std::optional<int> episodes) {
  const int64_t start = seed_start.value_or(task.eval.seed_start);
  const int n = episodes.value_or(task.eval.episodes);
  if (start < 0) throw ConfigError({"--seed-start"}, "must be >= 0");
  if (n < 1) throw ConfigError({"--episodes"}, "must be >= 1");
  std::vector<uint64_t> seeds(n);
  for (int i = 0; i < n; ++i) seeds[i] = static_cast<uint64_t>(start + i);
  return seeds;
}

const SplitConfig& SplitOf(const TaskConfig& task, EvalSplit split) {
  return split == EvalSplit::kTest ? task.eval : task.validation;
}

std::vector<uint64_t> EvalSeeds(const TaskConfig& task, EvalSplit split, std::optional<int64_t> seed_start,
                                std::optional<int> episodes) {
  const SplitConfig& s = SplitOf(task, split);
  return EvalSeeds(task, seed_start.value_or(s.seed_start), episodes.value_or(s.episodes));
}

void CheckTuningSeeds(const std::vector<uint64_t>& seeds, const TaskConfig& task, const SourceLocation& where) {
  for (uint64_t s : seeds) {
    for (const auto& [name, split] : {std::pair<const char*, const SplitConfig*>{"demos", &task.demos},
                                      std::pair<const char*, const SplitConfig*>{"eval (test)", &task.eval}}) {
      if (static_cast<int64_t>(s) >= split->seed_start && static_cast<int64_t>(s) < split->end()) {
        throw ConfigError(where, "seed " + std::to_string(s) + " of an evaluation used for training or tuning is in " +
                                     task.name + "'s " + name + " range [" + std::to_string(split->seed_start) + ", " +
                                     std::to_string(split->end()) + "): tune on the validation seeds from " +
                                     std::to_string(task.validation.seed_start) + " only");
      }
    }
  }
}

std::vector<uint64_t> ValidationSeeds(const TaskConfig& task, const ValidationEvalConfig& config,
                                      const SourceLocation& where) {
  if (config.episodes > task.validation.episodes) {
    throw ConfigError(where, "validation_eval.episodes (" + std::to_string(config.episodes) + ") exceeds " + task.name +
                                 "'s validation range (" + std::to_string(task.validation.episodes) +
                                 " seeds from " + std::to_string(task.validation.seed_start) +
                                 "): evaluate on at most " + std::to_string(task.validation.episodes) +
                                 " episodes, or enlarge the task's `validation` split");
  }
  const std::vector<uint64_t> seeds = EvalSeeds(task, EvalSplit::kValidation, std::nullopt, config.episodes);
  CheckTuningSeeds(seeds, task, where);
  return seeds;
}

InTrainingEval InTrainingEvalOf(const std::vector<EpisodeRecord>& records) {
  const EvalSummary s = Summarize(records);
  InTrainingEval e;
  e.episodes = s.episodes;
  e.success_once = s.success_rate();
  e.success_at_end = s.success_at_end_rate();
  for (const EpisodeRecord& r : records) {
    for (const auto& [name, value] : r.metrics) e.metrics.emplace(name, kNaN);
  }
  for (const auto& [name, mean] : s.mean_metrics) e.metrics[name] = mean;
  return e;
}

std::function<InTrainingEval(Policy*, int64_t)> ValidationEvaluator(const TaskConfig& task,
                                                                    const ValidationEvalConfig& config,
                                                                    EvalOptions options, const SourceLocation& where) {
  const std::vector<uint64_t> seeds = ValidationSeeds(task, config, where);
  options.video_episodes = 0;
  return [task, seeds, options](Policy* policy, int64_t step) {
    EvalOptions o = options;
    o.label = options.label + " step " + std::to_string(step);
    return InTrainingEvalOf(Evaluate(policy, task, seeds, o));
  };
}

void CheckSeedsDisjoint(const std::vector<uint64_t>& seeds, const TaskConfig& task,
                        const std::vector<uint64_t>& train_seeds) {
  const std::set<uint64_t> used(train_seeds.begin(), train_seeds.end());
  const uint64_t lo = static_cast<uint64_t>(task.demos.seed_start),
                 hi = lo + static_cast<uint64_t>(task.demos.episodes);
  for (uint64_t s : seeds) {
    if ((s >= lo && s < hi) || used.count(s)) {
      throw ConfigError({"--seed-start"},
                        "evaluation seed " + std::to_string(s) +
                            " is a training seed (the task's demonstrations use [" + std::to_string(lo) +
                            ", " + std::to_string(hi) + ")" +
                            (used.count(s) ? ", and the policy was trained on it" : "") +
                            "): evaluate on held-out seeds, e.g. the task's eval split from " +
                            std::to_string(task.eval.seed_start));
    }
  }
}

TaskConfig TaskConfigOfCheckpoint(const std::string& dir, const std::vector<std::string>& overrides) {
  const CheckpointReader r(CheckpointPath(dir));
  return LoadTaskConfigFromString(r.GetMetadata("task_config_yaml"), r.path() + ":/metadata/task_config_yaml",
                                  overrides);
}

}  // namespace difftop
