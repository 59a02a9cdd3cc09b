#include "envs/camera.h"

namespace difftop {

Eigen::Isometry3d LookAt(const Eigen::Vector3d& p, const Eigen::Vector3d& q, const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (q - p).normalized();
  const Eigen::Vector3d x = z.cross(up).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear().col(0) = x;
  X.linear().col(1) = y;
  X.linear().col(2) = z;
  X.translation() = p;
  return X;
}

Eigen::Isometry3d CameraPose(const CameraConfig& c, const Eigen::Isometry3d& X_WG) {
  const Eigen::Isometry3d X_MC =
      LookAt(Eigen::Vector3d(c.position_m.data()), Eigen::Vector3d(c.look_at_m.data()), Eigen::Vector3d(c.up.data()));
  return c.mount == "gripper" ? X_WG * X_MC : X_MC;
}

}  // namespace difftop
