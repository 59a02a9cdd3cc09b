#pragma once
/// The environment: a task's scene in Bullet, its cameras and the observation pipeline.
///
///   auto env = std::make_unique<Env>(MakeTask("lift_cube"), EnvOptions{{"state", "rgb"}});
///   Observation obs = env->Reset(/*seed=*/3);
///   while (true) {
///     StepResult r = env->Step(policy.Act(obs));
///     if (r.done) break;
///     obs = std::move(r.observation);
///   }
///
/// Determinism: Reset(seed) rebuilds the Bullet world from scratch and seeds every random choice from
/// (task name, seed) alone, so the same seed and actions give bit-identical states and images, in any
/// process, in any order. Episodes end after horizon_steps control steps, when the success condition
/// has held for `stop_after_success_steps` consecutive steps (if > 0) or for the task's own
/// `end_on_success_steps` (if > 0; push_t ends on reaching its coverage), or when the task reports a
/// failure (e.g. the object fell off the table) or the observation pipeline fails (an empty point
/// cloud): then info.failure says why. Not thread-safe (one Env per thread: it owns an EGL context when
/// it renders).

#include <Eigen/Core>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/observation.h"
#include "envs/render/renderer.h"
#include "envs/scene.h"
#include "envs/task.h"
#include "perception/point_cloud.h"

namespace difftop {

class SceneRenderer;

struct EnvOptions {
  /// Observation modes to produce, a subset of the task's `observations`: state | rgb | pointcloud.
  std::vector<std::string> observations = {"state"};
  /// Also keep depth and segmentation in Observation::images (demonstration recording wants them).
  bool keep_depth = false;
  /// End the episode once success has held this many consecutive control steps (0: never).
  int stop_after_success_steps = 0;
  RendererOptions renderer;
};

struct StepInfo {
  int step = 0;               // control steps taken so far
  bool success = false;       // success condition now
  bool success_once = false;  // success condition held at some step of this episode
  std::map<std::string, double> metrics;
  std::string failure;        // non-empty when the episode ended early because something failed
  std::string end_reason;     // "horizon" | "success" | "failure" (set when done)
};

struct StepResult {
  Observation observation;
  double reward = 0.0;
  bool done = false;
  StepInfo info;
};

class Env {
 public:
  Env(std::unique_ptr<Task> task, EnvOptions options);
  ~Env();

  Observation Reset(uint64_t seed);
  /// One control step: action has action_dim() values in [-1, 1] (clipped), applied by the task
  /// (Task::ApplyAction; the robot's controller unless the task has its own actuators) over
  /// config.substeps() physics steps (Task::ApplySubstep before each). The reward is Task::Reward (the
  /// config's dense or sparse reward, docs/rewards.md). Throws std::invalid_argument for an action of
  /// another size, std::logic_error when called after done.
  StepResult Step(const Eigen::VectorXf& action);

  int action_dim() const { return task_->config().robot.action_dim(); }
  int horizon_steps() const { return task_->config().horizon_steps; }
  const TaskConfig& config() const { return task_->config(); }
  const Scene& scene() const { return *scene_; }
  Scene& scene() { return *scene_; }
  const Task& task() const { return *task_; }
  uint64_t seed() const { return seed_; }
  int steps() const { return steps_; }
  const EnvOptions& options() const { return options_; }

  /// The current observation (renders if the modes need images).
  Observation Observe();
  /// Renders every configured camera with RGB, depth and segmentation.
  std::vector<CameraImage> RenderAll();
  /// Point cloud of the current state with the task's pointcloud settings; `views` must hold depth for
  /// the cameras it names.
  PointCloudResult ComputePointCloud(const std::vector<CameraImage>& views);
  /// World state (poses, velocities, joint states) followed by the controller's targets.
  Eigen::VectorXd FlatState() const;
  /// Names of segmentation ids: segmentation_names()[id] (robot parts and objects).
  std::vector<std::string> segmentation_names() const;

 private:
  bool Wants(const std::string& mode) const;
  // Whether success has now held for `steps` (> 0) consecutive steps.
  bool EndsOnSuccess(int steps) const { return steps > 0 && success_streak_ >= steps; }
  SceneRenderer* renderer();

  std::unique_ptr<Task> task_;
  EnvOptions options_;
  std::unique_ptr<Scene> scene_;
  std::unique_ptr<SceneRenderer> renderer_;
  PointCloudWorkspace point_cloud_ws_;
  uint64_t seed_ = 0;
  int steps_ = 0;
  int success_streak_ = 0;
  bool success_once_ = false;
  bool done_ = true;
};

}  // namespace difftop
