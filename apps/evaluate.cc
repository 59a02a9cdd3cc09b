#include "apps/evaluate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <set>

#include "learning/policy_checkpoint.h"
#include "core/errors.h"
#include "core/paths.h"
#include "core/progress.h"
#include "envs/env.h"
#include "perception/video.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string Fixed(double x, int digits) {
  char buf[48];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, x);
  return buf;
}

}  // namespace

std::vector<EpisodeRecord> Evaluate(Policy* policy, const TaskConfig& task,
                                    const std::vector<uint64_t>& seeds, const EvalOptions& options) {
  EnvOptions env_options;
  env_options.observations = {policy->observation_mode()};
  env_options.stop_after_success_steps = options.stop_after_success_steps;
  Env env(MakeTask(task), env_options);
  const CameraConfig* video_camera = nullptr;
  if (options.video_episodes > 0) {
    for (const CameraConfig& c : task.cameras) {
      if (options.video_camera.empty() || c.name == options.video_camera) {
        video_camera = &c;
        break;
      }
    }
    if (video_camera == nullptr) {
      throw ConfigError({task.source_file, 0, 0}, "video camera '" + options.video_camera +
                                                      "' is not a camera of task '" + task.name + "'");
    }
    MakeDirs(options.video_dir);
  }
  const bool needs_points = policy->observation_mode() == "pointcloud";
  std::vector<EpisodeRecord> records;
  ProgressBar bar(options.label, static_cast<int64_t>(seeds.size()));
  int successes = 0;
  for (std::size_t i = 0; i < seeds.size(); ++i) {
    EpisodeRecord r;
    r.task = task.name;
    r.policy = policy->kind();
    r.obs = policy->observation_mode();
    r.seed = seeds[i];
    for (const std::string& m : task.metrics) r.metrics[m] = r.max_metrics[m] = kNaN;
    Observation obs = env.Reset(seeds[i]);
    policy->Reset(seeds[i]);
    std::unique_ptr<VideoWriter> video;
    if (static_cast<int>(i) < options.video_episodes) {
      video = std::make_unique<VideoWriter>(options.video_dir + "/seed_" + std::to_string(seeds[i]) + ".mp4",
                                            video_camera->width, video_camera->height, task.control_hz);
    }
    auto frame = [&] {
      if (!video) return;
      for (const CameraImage& v : env.RenderAll()) {
        if (v.name == video_camera->name) video->Write(v);
      }
    };
    frame();
    const int64_t failures_before = policy->stats().numerical_failures;
    double act_seconds = 0.0;
    if (needs_points && obs.points.cols() == 0) r.failure = "empty point cloud at reset";
    while (r.failure.empty()) {
      const auto t0 = std::chrono::steady_clock::now();
      const Eigen::VectorXf action = policy->Act(obs);
      act_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (!action.allFinite()) {
        r.failure = "non-finite action";
        break;
      }
      StepResult step = env.Step(action);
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
    successes += r.success_once ? 1 : 0;
    records.push_back(std::move(r));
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
  Json j = Json::Object();
  j.Set("task", r.task).Set("policy", r.policy).Set("obs", r.obs).Set("seed", r.seed);
  j.Set("success_once", r.success_once).Set("success_at_end", r.success_at_end);
  for (const auto& [name, value] : r.metrics) j.Set(name, value);
  for (const auto& [name, value] : r.max_metrics) j.Set("max_" + name, value);
  j.Set("steps", r.steps)
      .Set("ms_per_action", r.ms_per_action)
      .Set("numerical_failures", r.numerical_failures);
  j.Set("failure", r.failure.empty() ? Json() : Json(r.failure));
  return j;
}

EpisodeRecord EpisodeFromJson(const Json& j) {
  static const std::set<std::string> fixed = {"task",   "policy",        "obs",
                                              "seed",   "success_once",  "success_at_end",
                                              "steps",  "ms_per_action", "numerical_failures",
                                              "failure"};
  EpisodeRecord r;
  r.task = j.at("task").as_string();
  r.policy = j.at("policy").as_string();
  r.obs = j.at("obs").as_string();
  r.seed = static_cast<uint64_t>(j.at("seed").as_int64());
  r.success_once = j.at("success_once").as_bool();
  r.success_at_end = j.at("success_at_end").as_bool();
  r.steps = static_cast<int>(j.at("steps").as_int64());
  r.ms_per_action = j.at("ms_per_action").as_double();
  r.numerical_failures = j.at("numerical_failures").as_int64();
  r.failure = j.at("failure").is_null() ? "" : j.at("failure").as_string();
  for (const auto& [key, value] : j.members()) {
    if (fixed.count(key)) continue;
    const double v = value.is_null() ? kNaN : value.as_double();
    if (key.rfind("max_", 0) == 0) {
      r.max_metrics[key.substr(4)] = v;
    } else {
      r.metrics[key] = v;
    }
  }
  return r;
}

void WriteEpisodesJsonl(const std::string& path, const std::vector<EpisodeRecord>& records) {
  std::string text;
  for (const EpisodeRecord& r : records) text += EpisodeToJson(r).Dump() + "\n";
  WriteFileAtomic(path, text);
}

std::vector<EpisodeRecord> ReadEpisodesJsonl(const std::string& path) {
  std::vector<EpisodeRecord> out;
  const std::vector<Json> lines = ReadJsonLines(path);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    try {
      out.push_back(EpisodeFromJson(lines[i]));
    } catch (const std::invalid_argument& e) {
      throw DataError({path, static_cast<int>(i + 1), 1}, std::string("not an episode record: ") + e.what());
    }
  }
  return out;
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
  auto rate = [&](int k, const Interval& ci) {
    return Fixed(s.episodes ? static_cast<double>(k) / s.episodes : 0.0, 2) + " [" + Fixed(ci.lo, 2) + ", " +
           Fixed(ci.hi, 2) + "] (" + std::to_string(k) + "/" + std::to_string(s.episodes) +
           " episodes, 95% Wilson)";
  };
  std::string out = "success        " + rate(s.successes_once, s.success_once_ci) + "\n";
  out += "success at end " + rate(s.successes_at_end, s.success_at_end_ci) + "\n";
  for (const auto& [k, v] : s.mean_metrics) {
    out += "mean " + k + " " + Fixed(v, 4);
    if (s.mean_max_metrics.count(k))
      out += " (mean max over the episode " + Fixed(s.mean_max_metrics.at(k), 4) + ")";
    out += "\n";
  }
  out += "ms per action  " + Fixed(s.mean_ms_per_action, 3) + " (mean over episodes)\n";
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
  if (start < 0) throw ConfigError({"--seed-start", 0, 0}, "--seed-start must be >= 0");
  if (n < 1) throw ConfigError({"--episodes", 0, 0}, "--episodes must be >= 1");
  std::vector<uint64_t> seeds(n);
  for (int i = 0; i < n; ++i) seeds[i] = static_cast<uint64_t>(start + i);
  return seeds;
}

void CheckSeedsDisjoint(const std::vector<uint64_t>& seeds, const TaskConfig& task,
                        const std::vector<uint64_t>& train_seeds) {
  const std::set<uint64_t> used(train_seeds.begin(), train_seeds.end());
  const uint64_t lo = static_cast<uint64_t>(task.demos.seed_start),
                 hi = lo + static_cast<uint64_t>(task.demos.episodes);
  for (uint64_t s : seeds) {
    if ((s >= lo && s < hi) || used.count(s)) {
      throw ConfigError({"--seed-start", 0, 0},
                        "evaluation seed " + std::to_string(s) +
                            " is a training seed (the task's demonstrations use [" + std::to_string(lo) +
                            ", " + std::to_string(hi) + ")" +
                            (used.count(s) ? ", and the policy was trained on it" : "") +
                            "): evaluate on held-out seeds, e.g. the task's eval split from " +
                            std::to_string(task.eval.seed_start));
    }
  }
}

TaskConfig TaskConfigOfCheckpoint(const std::string& dir) {
  const CheckpointReader r(CheckpointPath(dir));
  return LoadTaskConfigFromString(r.GetMetadata("task_config_yaml"),
                                  r.path() + ":/metadata/task_config_yaml");
}

}  // namespace difftop
