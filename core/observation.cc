#include "core/observation.h"

#include <cmath>
#include <stdexcept>

namespace difftop {

Intrinsics Intrinsics::FromFov(int width, int height, double fov_deg) {
  Intrinsics k;
  k.width = width;
  k.height = height;
  k.fy = 0.5 * height / std::tan(0.5 * fov_deg * M_PI / 180.0);
  k.fx = k.fy;
  k.cx = 0.5 * width;
  k.cy = 0.5 * height;
  return k;
}

Eigen::Isometry3d LookAt(const Eigen::Vector3d& p_WEye, const Eigen::Vector3d& p_WTarget,
                         const Eigen::Vector3d& up_W) {
  const Eigen::Vector3d forward = p_WTarget - p_WEye;
  const Eigen::Vector3d right = forward.cross(up_W);
  if (!(forward.norm() > 0.0)) throw std::invalid_argument("LookAt: the eye is at the target");
  if (!(right.norm() > 1e-9 * forward.norm() * up_W.norm())) {
    throw std::invalid_argument("LookAt: the view direction is parallel to up_W");
  }
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
  const Eigen::Vector3d z = forward.normalized(), x = right.normalized();
  X_WC.linear().col(0) = x;
  X_WC.linear().col(1) = z.cross(x);
  X_WC.linear().col(2) = z;
  X_WC.translation() = p_WEye;
  return X_WC;
}

}  // namespace difftop
