#include "envs/camera.h"

#include "envs/render/renderer.h"

namespace difftop {

Eigen::Isometry3d CameraPose(const CameraConfig& c, const Eigen::Isometry3d& X_WG) {
  const Eigen::Isometry3d X_MC =
      LookAt(Eigen::Vector3d(c.position_m.data()), Eigen::Vector3d(c.look_at_m.data()), Eigen::Vector3d(c.up.data()));
  return c.mount == "gripper" ? X_WG * X_MC : X_MC;
}

}  // namespace difftop
