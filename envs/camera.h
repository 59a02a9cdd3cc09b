#pragma once
/// Cameras from YAML: intrinsics from width, height and vertical field of view; a pose fixed in the
/// world or mounted on the gripper (then position_m / look_at_m / up are in the TCP frame G and the
/// camera moves with the gripper).
///
///   cameras:
///     - {name: front, width: 84, height: 84, fov_deg: 55, position_m: [0.55, 0.0, 0.45], look_at_m: [0, 0, 0]}
///     - {name: wrist, mount: gripper, position_m: [-0.06, 0, 0.06], look_at_m: [0, 0, -0.1], up: [1, 0, 0]}

#include <Eigen/Geometry>
#include <array>
#include <string>

#include "core/limits.h"
#include "core/observation.h"
#include "core/yaml_io.h"

namespace difftop {

struct CameraConfig {
  std::string name = "front";
  int width = 84;
  int height = 84;
  double fov_deg = 55.0;  // vertical
  std::string mount = "world";  // world | gripper
  std::array<double, 3> position_m = {0.55, 0.0, 0.45};
  std::array<double, 3> look_at_m = {0.0, 0.0, 0.0};
  std::array<double, 3> up = {0.0, 0.0, 1.0};
  double near_m = 0.01;
  double far_m = 5.0;
  SourceLocation where;

  template <class A>
  void Serialize(A* a) {
    a->Location(&where);
    a->Visit("name", &name, Constraint::NonEmpty());
    a->Visit("width", &width, Constraint::Range(8, limits::kMaxImageSide));
    a->Visit("height", &height, Constraint::Range(8, limits::kMaxImageSide));
    a->Visit("fov_deg", &fov_deg, Constraint::Range(1.0, 170.0));
    a->Visit("mount", &mount, Constraint::OneOf({"world", "gripper"}));
    a->Visit("position_m", &position_m, Constraint::Range(-limits::kMaxPosition, limits::kMaxPosition));
    a->Visit("look_at_m", &look_at_m, Constraint::Range(-limits::kMaxPosition, limits::kMaxPosition));
    a->Visit("up", &up, Constraint::Range(-1000000.0, 1000000.0));
    a->Visit("near_m", &near_m, Constraint::Range(limits::kMinLength, limits::kMaxDepth));
    a->Visit("far_m", &far_m, Constraint::Range(limits::kMinLength, limits::kMaxDepth));
    a->Require(near_m < far_m, "camera '" + name + "': need near_m < far_m");
    const Eigen::Vector3d d = Eigen::Vector3d(look_at_m.data()) - Eigen::Vector3d(position_m.data());
    a->Require(d.norm() > 1e-6, "camera '" + name + "': look_at_m must differ from position_m");
    a->Require(d.normalized().cross(Eigen::Vector3d(up.data())).norm() > 1e-6,
               "camera '" + name + "': 'up' must not be parallel to the viewing direction");
  }
  Intrinsics intrinsics() const { return Intrinsics::FromFov(width, height, fov_deg); }
};

/// Camera pose X_WC (OpenCV axes: x right, y down, z forward) given the TCP pose X_WG.
Eigen::Isometry3d CameraPose(const CameraConfig& camera, const Eigen::Isometry3d& X_WG);

}  // namespace difftop
