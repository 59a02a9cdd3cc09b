#pragma once
/// What a policy sees. Plain Eigen / std containers only, so that policy/ and baselines/ never need
/// Bullet, PCL or OpenCV headers.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

namespace difftop {

/// Pinhole intrinsics in pixels, OpenCV convention (x right, y down, z forward; pixel centres at
/// integer + 0.5 in continuous coordinates, i.e. pixel (u, v) is centred at (u + 0.5, v + 0.5)).
struct Intrinsics {
  int width = 0;
  int height = 0;
  double fx = 0.0, fy = 0.0;  // focal lengths, pixels
  double cx = 0.0, cy = 0.0;  // principal point, pixels (continuous coordinates)
  /// Square pixels, vertical field of view `fov_deg`, principal point at the image centre.
  static Intrinsics FromFov(int width, int height, double fov_deg);
};

/// The pose X_WC of a camera at p_WEye looking at p_WTarget, in OpenCV camera axes (z forward, x right,
/// y down), with up_W pointing up in the image (the image's y axis is the projection of -up_W).
/// Throws std::invalid_argument if the eye is at the target or the view direction is parallel to up_W.
Eigen::Isometry3d LookAt(const Eigen::Vector3d& p_WEye, const Eigen::Vector3d& p_WTarget,
                         const Eigen::Vector3d& up_W = Eigen::Vector3d::UnitZ());

/// One rendered camera view. Images are row-major, row 0 at the top.
struct CameraImage {
  std::string name;
  Intrinsics intrinsics;
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();  // camera pose in world, OpenCV camera axes
  std::vector<uint8_t> rgb;           // height * width * 3
  std::vector<float> depth_m;         // height * width; z-depth along the optical axis, metres; +inf: no hit
  std::vector<int32_t> segmentation;  // height * width; object id, -1 for background
};

/// One observation of the environment.
struct Observation {
  /// Proprioception (robot only): end-effector position (3, metres, world), sin/cos of yaw (2),
  /// finger opening (1, metres). Layout documented by the robot; see envs/robot.h.
  Eigen::VectorXf proprio;
  /// Privileged low-dimensional task state (object poses etc.); the task documents its layout.
  Eigen::VectorXf state;
  /// Requested camera views (empty unless the observation mode needs images).
  std::vector<CameraImage> images;
  /// Processed point cloud, one column per point: rows x, y, z (metres, in the configured frame), and
  /// r, g, b in [0, 1] when colour is on. Empty unless the observation mode needs points.
  Eigen::MatrixXf points;
};

}  // namespace difftop
