#include "tasks/demos.h"

#include <algorithm>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "core/progress.h"
#include "perception/video.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

bool Has(const std::vector<std::string>& v, const std::string& x) { return std::find(v.begin(), v.end(), x) != v.end(); }

}  // namespace

void AppendObservation(const Observation& obs, const std::vector<std::string>& modes, DemoEpisode* e) {
  e->AppendObs("agent_pos", {obs.proprio.size()}, obs.proprio.data());
  e->AppendObs("object", {obs.state.size()}, obs.state.data());
  for (const CameraImage& v : obs.images) {
    const int64_t h = v.intrinsics.height, w = v.intrinsics.width;
    if (Has(modes, "rgb") && !v.rgb.empty()) e->AppendObs("rgb_" + v.name, {h, w, 3}, v.rgb.data());
    if (!v.depth_m.empty()) e->AppendObs("depth_" + v.name, {h, w}, v.depth_m.data());
  }
  if (Has(modes, "pointcloud")) {
    // Stored as (N, rows): point-major, like numpy's (N, 3) point arrays. Eigen's column-major 3 x N
    // storage is exactly that layout.
    e->AppendObs("points", {obs.points.cols(), obs.points.rows()}, obs.points.data());
  }
}

DemoEpisode RunExpertEpisode(Env* env, uint64_t seed, const std::vector<std::string>& modes) {
  DemoEpisode e;
  e.seed = seed;
  e.action_dim = env->action_dim();
  Observation obs = env->Reset(seed);
  std::unique_ptr<Expert> expert = env->task().MakeExpert();
  Rng expert_rng(EpisodeSeed(env->config().name, "expert", seed));
  expert->Reset(&expert_rng);
  e.mode = expert->mode();
  while (true) {
    const Eigen::VectorXd state = env->FlatState();
    e.state_dim = static_cast<int>(state.size());
    const Eigen::VectorXf action = expert->Act(env->scene());
    AppendObservation(obs, modes, &e);
    e.states.insert(e.states.end(), state.data(), state.data() + state.size());
    e.actions.insert(e.actions.end(), action.data(), action.data() + action.size());
    StepResult r = env->Step(action);
    e.rewards.push_back(static_cast<float>(r.reward));
    e.dones.push_back(r.done ? 1 : 0);
    if (r.done) {
      e.success = r.info.success;
      break;
    }
    obs = std::move(r.observation);
  }
  return e;
}

RecordStats RecordDemos(const TaskConfig& config, const RecordOptions& options, const std::string& path) {
  const int64_t first = config.demos.seed_start;
  TaskConfig recorded = config;  // the demonstration range as recorded: options.episodes from demos.seed_start
  recorded.demos.episodes = options.episodes;
  if (const std::string overlap = recorded.SplitOverlap(); !overlap.empty()) {
    throw ConfigError({config.source_file, 0, 0}, "recording " + std::to_string(options.episodes) +
                                                      " demonstrations: " + overlap + " (or record fewer episodes)");
  }
  EnvOptions env_options;
  env_options.observations = options.observations;
  env_options.stop_after_success_steps = options.stop_after_success_steps;
  Env env(MakeTask(config), env_options);
  DemoWriter writer(path, config.name, RecordedTaskYaml(config));
  if (!options.cache_key.empty()) writer.SetCacheKey(options.cache_key);
  RecordStats stats;
  ProgressBar bar("demos " + config.name, options.episodes);
  for (int i = 0; i < options.episodes; ++i) {
    DemoEpisode e = RunExpertEpisode(&env, static_cast<uint64_t>(first + i), options.observations);
    ++stats.attempted;
    stats.succeeded += e.success ? 1 : 0;
    if (e.success || options.keep_failed) {
      writer.Write(e);
      ++stats.kept;
    } else {
      ++stats.dropped;
    }
    if (options.progress) {
      bar.Update(i + 1, "kept " + std::to_string(stats.kept) + ", dropped " + std::to_string(stats.dropped));
    }
  }
  if (options.require_kept && stats.kept == 0) {
    throw std::runtime_error("the scripted expert of " + config.name + " succeeded on none of its " +
                             std::to_string(stats.attempted) + " demonstration seeds");
  }
  writer.Finish(stats.attempted, stats.dropped);
  if (options.progress) {
    bar.Finish("kept " + std::to_string(stats.kept) + ", dropped " + std::to_string(stats.dropped) +
               " unsuccessful");
  }
  return stats;
}

ReplayReport ReplayDemo(const std::string& path, int k, const std::string& video_path, const std::string& camera) {
  const DemoFileInfo info = ReadDemoFileInfo(path);
  const TaskConfig config = LoadTaskConfigFromString(info.env_meta, path + ":/data.attrs['env_meta']");
  const DemoEpisode e = ReadDemoEpisode(path, k, {"agent_pos"});
  EnvOptions options;
  Env env(MakeTask(config), options);
  env.Reset(e.seed);
  std::unique_ptr<VideoWriter> video;
  const CameraConfig* cam = nullptr;
  if (!video_path.empty()) {
    for (const CameraConfig& c : config.cameras) {
      if (camera.empty() || c.name == camera) {
        cam = &c;
        break;
      }
    }
    if (cam == nullptr) throw ConfigError({"--camera", 0, 0}, "the task has no camera '" + camera + "'");
    video = std::make_unique<VideoWriter>(video_path, cam->width, cam->height, config.control_hz);
  }
  auto frame = [&] {
    if (!video) return;
    for (CameraImage& v : env.RenderAll()) {
      if (v.name == cam->name) video->Write(v);
    }
  };
  ReplayReport report;
  report.states_match = true;
  const int64_t T = e.num_samples();
  for (int64_t t = 0; t < T; ++t) {
    frame();
    const Eigen::VectorXd s = env.FlatState();
    const double* stored = e.states.data() + t * e.state_dim;
    if (s.size() != e.state_dim) {
      report.states_match = false;
      report.first_mismatch_step = static_cast<int>(t);
      report.max_abs_state_diff = std::numeric_limits<double>::infinity();
      break;
    }
    for (int i = 0; i < e.state_dim; ++i) {
      const double d = std::abs(s[i] - stored[i]);
      report.max_abs_state_diff = std::max(report.max_abs_state_diff, d);
    }
    if (std::memcmp(s.data(), stored, sizeof(double) * e.state_dim) != 0 && report.first_mismatch_step < 0) {
      report.states_match = false;
      report.first_mismatch_step = static_cast<int>(t);
    }
    const Eigen::Map<const Eigen::VectorXf> a(e.actions.data() + t * e.action_dim, e.action_dim);
    const StepResult r = env.Step(a);
    report.steps = static_cast<int>(t + 1);
    report.success = r.info.success;
    if (r.done && t + 1 < T) break;
  }
  frame();
  return report;
}

}  // namespace difftop
