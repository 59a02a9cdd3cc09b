#include "apps/data_checks.h"

#include "core/demo_file.h"
#include "core/errors.h"
#include "core/format.h"
#include "envs/env.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

[[noreturn]] void Mismatch(const std::string& path, const std::string& object, const std::string& found) {
  throw DataError({path, 0, 0}, object + ": " + found +
                                    ": the stored task config does not belong to these networks (a damaged or "
                                    "edited checkpoint?); retrain, or evaluate the checkpoint it came from");
}

// The sizes of the first observation of `task` in `mode`.
Observation FirstObservation(const TaskConfig& task, const std::string& mode) {
  EnvOptions options;
  options.observations = {mode};
  Env env(MakeTask(task), options);
  return env.Reset(static_cast<uint64_t>(task.eval.seed_start));
}

void CheckCameras(const std::string& path, const PolicyMetadata& m, const Observation& obs) {
  for (const CameraDims& c : m.obs_dims.cameras) {
    const CameraImage* found = nullptr;
    for (const CameraImage& image : obs.images) {
      if (image.name == c.name) found = &image;
    }
    if (found == nullptr) {
      Mismatch(path, "/metadata/obs_dims_yaml",
               "the networks read camera '" + c.name + "', which task '" + m.task_name + "' does not have");
    }
    if (found->intrinsics.height != c.height || found->intrinsics.width != c.width) {
      Mismatch(path, "/metadata/obs_dims_yaml",
               "camera '" + c.name + "' is " + std::to_string(found->intrinsics.width) + "x" +
                   std::to_string(found->intrinsics.height) + " in task '" + m.task_name +
                   "', but the networks read " + std::to_string(c.width) + "x" + std::to_string(c.height));
    }
  }
}

}  // namespace

void CheckDemosFitTask(const std::string& demos_path, const TaskConfig& task) {
  const DemoFileInfo info = ReadDemoFileInfo(demos_path);
  const auto it = info.datasets.find("actions");
  if (it == info.datasets.end()) return;  // no demonstrations: the dataset says so
  const h5::Shape& shape = it->second.shape;
  const int want = task.robot.action_dim();
  if (shape.size() != 2 || shape[1] != want) {
    throw DataError({demos_path, 0, 0},
                    "/data/demo_0/actions: shape " + h5::ShapeToString(shape) + ", but task '" + task.name +
                        "' has " + std::to_string(want) + " actions per step (" + Join(task.robot.actions) +
                        "): the file belongs to another task or was edited; record it with `difftop demos "
                        "--task " + task.name + "`");
  }
}

void CheckCheckpointFitsTask(const std::string& path, const PolicyMetadata& m, const TaskConfig& task) {
  if (m.action_dim != task.robot.action_dim()) {
    Mismatch(path, "/metadata/action_dim",
             "the networks output " + std::to_string(m.action_dim) + " actions, task '" + task.name + "' takes " +
                 std::to_string(task.robot.action_dim()) + " (" + Join(task.robot.actions) + ")");
  }
  const Observation obs = FirstObservation(task, m.observation_mode);
  const ObsDims& d = m.obs_dims;
  auto check = [&](const char* what, int networks, Eigen::Index task_size) {
    if (networks != task_size) {
      Mismatch(path, "/metadata/obs_dims_yaml",
               std::string(what) + " has " + std::to_string(task_size) + " values in task '" + task.name +
                   "', but the networks read " + std::to_string(networks));
    }
  };
  check("proprio", d.proprio_dim, obs.proprio.size());
  if (m.observation_mode == "state") check("state", d.state_dim, obs.state.size());
  if (m.observation_mode == "rgb") CheckCameras(path, m, obs);
  if (m.observation_mode == "pointcloud") {
    check("each point", d.point_rows, obs.points.rows());
    if (task.pointcloud.num_points > 0) check("the point cloud (points)", d.num_points, obs.points.cols());
  }
}

}  // namespace difftop
