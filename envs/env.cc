#include "envs/env.h"

#include <algorithm>
#include <stdexcept>

#include "envs/scene_renderer.h"

namespace difftop {

Env::Env(std::unique_ptr<Task> task, EnvOptions options) : task_(std::move(task)), options_(std::move(options)) {
  for (const std::string& mode : options_.observations) {
    const auto& offered = task_->config().observations;
    if (std::find(offered.begin(), offered.end(), mode) == offered.end()) {
      std::string list;
      for (const std::string& o : offered) list += (list.empty() ? "" : ", ") + o;
      throw ConfigError({task_->config().source_file, 0, 0}, "task '" + task_->config().name +
                                                                 "' does not offer observation mode '" + mode +
                                                                 "' (it offers: " + list + ")");
    }
  }
}

Env::~Env() = default;

bool Env::Wants(const std::string& mode) const {
  return std::find(options_.observations.begin(), options_.observations.end(), mode) != options_.observations.end();
}

SceneRenderer* Env::renderer() {
  if (!renderer_) {
    // Created on first use (Reset, or RenderAll on a state-only Env): it starts with the current scene.
    renderer_ = std::make_unique<SceneRenderer>(options_.renderer);
    if (scene_) renderer_->SetScene(*scene_);
  }
  return renderer_.get();
}

Observation Env::Reset(uint64_t seed) {
  seed_ = seed;
  steps_ = 0;
  success_streak_ = 0;
  success_once_ = false;
  done_ = false;
  scene_.reset();  // the old world goes first: nothing survives from the previous episode
  scene_ = std::make_unique<Scene>(task_->config());
  Rng rng(EpisodeSeed(task_->config().name, "reset", seed));
  task_->BuildScene(scene_.get(), &rng);
  if (renderer_) {
    renderer_->SetScene(*scene_);
  } else if (Wants("rgb") || Wants("pointcloud") || options_.keep_depth) {
    renderer();
  }
  // Let the scene settle for one control period with the robot holding its home pose.
  for (int s = 1; s <= task_->config().substeps(); ++s) {
    task_->ApplySubstep(scene_.get(), s, task_->config().substeps());
    scene_->world().Step();
  }
  return Observe();
}

std::vector<CameraImage> Env::RenderAll() {
  if (!scene_) throw std::logic_error("Env::RenderAll before Reset");
  SceneRenderer* r = renderer();
  std::vector<CameraImage> views(task_->config().cameras.size());
  for (std::size_t i = 0; i < views.size(); ++i) {
    r->Render(*scene_, task_->config().cameras[i], true, true, true, &views[i]);
  }
  return views;
}

PointCloudResult Env::ComputePointCloud(const std::vector<CameraImage>& views) {
  const PointCloudConfig& pc = task_->config().pointcloud;
  const Eigen::Isometry3d X_FW = PoseOfWorldInFrame(pc.frame, scene_->robot().X_WB(), scene_->robot().X_WG());
  PointCloudResult result;
  ProcessPointCloud(views, X_FW, pc, &point_cloud_ws_, &result);
  return result;
}

Observation Env::Observe() {
  if (!scene_) throw std::logic_error("Env::Observe before Reset");
  Observation obs;
  obs.proprio = scene_->robot().Proprio();
  obs.state = task_->PrivilegedState(*scene_);
  const bool rgb = Wants("rgb");
  const bool points = Wants("pointcloud");
  if (rgb || points || options_.keep_depth) {
    SceneRenderer* r = renderer();
    const auto& cams = task_->config().cameras;
    const auto& pc_cams = task_->config().pointcloud.cameras;
    std::vector<CameraImage> views;
    views.reserve(cams.size());
    for (const CameraConfig& cam : cams) {
      const bool for_points = points && (pc_cams.empty() || std::find(pc_cams.begin(), pc_cams.end(), cam.name) != pc_cams.end());
      const bool need_rgb = rgb || options_.keep_depth || (for_points && task_->config().pointcloud.color);
      const bool need_depth = for_points || options_.keep_depth;
      if (!need_rgb && !need_depth) continue;
      CameraImage view;
      r->Render(*scene_, cam, need_rgb, need_depth, options_.keep_depth, &view);
      views.push_back(std::move(view));
    }
    if (points) {
      PointCloudResult pc = ComputePointCloud(views);
      if (!pc.empty) obs.points = std::move(pc.points);
    }
    if (rgb || options_.keep_depth) {
      if (!options_.keep_depth) {
        for (CameraImage& v : views) {
          v.depth_m.clear();
          v.segmentation.clear();
        }
      }
      obs.images = std::move(views);
    }
  }
  return obs;
}

StepResult Env::Step(const Eigen::VectorXf& action) {
  if (done_) throw std::logic_error("Env::Step called after the episode ended (call Reset)");
  if (action.size() != action_dim()) {
    throw std::invalid_argument("Env::Step: expected an action of " + std::to_string(action_dim()) +
                                " values, got " + std::to_string(action.size()));
  }
  task_->ApplyAction(scene_.get(), action);
  const int n = task_->config().substeps();
  for (int s = 1; s <= n; ++s) {
    task_->ApplySubstep(scene_.get(), s, n);
    scene_->world().Step();
  }
  ++steps_;
  StepResult r;
  r.info.step = steps_;
  r.info.success = task_->Success(*scene_);
  success_once_ = success_once_ || r.info.success;
  success_streak_ = r.info.success ? success_streak_ + 1 : 0;
  r.info.success_once = success_once_;
  r.info.metrics = task_->Metrics(*scene_);
  r.reward = task_->Reward(*scene_);
  std::string why;
  if (task_->Failed(*scene_, &why)) {
    r.info.failure = why;
    r.info.end_reason = "failure";
  } else if (EndsOnSuccess(options_.stop_after_success_steps) ||
             EndsOnSuccess(task_->config().end_on_success_steps)) {
    r.info.end_reason = "success";
  } else if (steps_ >= task_->config().horizon_steps) {
    r.info.end_reason = "horizon";
  }
  r.observation = Observe();
  if (Wants("pointcloud") && r.observation.points.cols() == 0 && r.info.failure.empty()) {
    r.info.failure = "empty point cloud (nothing inside the crop box: check pointcloud.crop_min_m / crop_max_m)";
    r.info.end_reason = "failure";
  }
  r.done = !r.info.end_reason.empty();
  done_ = r.done;
  return r;
}

Eigen::VectorXd Env::FlatState() const {
  const Eigen::VectorXd w = scene_->world().FlatState();
  const Eigen::VectorXd c = scene_->robot().ControllerState();
  Eigen::VectorXd s(w.size() + c.size());
  s << w, c;
  return s;
}

std::vector<std::string> Env::segmentation_names() const {
  std::vector<std::string> names;
  for (const Visual& v : scene_->world().visuals()) names.push_back(v.name);
  return names;
}

}  // namespace difftop
