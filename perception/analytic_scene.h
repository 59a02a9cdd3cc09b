#pragma once
/// An exactly ray-cast tabletop of boxes: the reference "renderer" for perception tests and benchmarks,
/// independent of the OpenGL renderer. It produces CameraImage views with the same conventions as
/// envs/ (OpenCV camera axes, z-depth in metres, +inf where a ray hits nothing, row 0 at the top).
///
///   AnalyticScene scene;                                   // table top: z = 0, |x|, |y| <= 0.6 m
///   scene.boxes.push_back({Eigen::Isometry3d(Eigen::Translation3d(0, 0, 0.05)), {0.05, 0.05, 0.05},
///                          {200, 30, 30}, 1});
///   CameraImage view = RenderAnalyticScene(scene, "front", Intrinsics::FromFov(84, 84, 60.0),
///                                          LookAt({0.6, 0.0, 0.6}, {0.0, 0.0, 0.0}));
///
/// Pixel (u, v) is the ray through continuous image coordinates (u + 0.5, v + 0.5); colours are flat (no
/// shading), so every pixel of an object has exactly the object's colour. Thread-safe (pure functions).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/observation.h"

namespace difftop {

/// A solid box: centre pose X_WO in world, half extents along its own axes (metres), flat colour, and its
/// segmentation id.
struct AnalyticBox {
  Eigen::Isometry3d X_WO = Eigen::Isometry3d::Identity();
  Eigen::Vector3d half_extents_m = Eigen::Vector3d::Constant(0.05);
  std::array<uint8_t, 3> rgb = {200, 40, 40};
  int32_t id = 1;
};

/// Boxes on an optional table: the square |x|, |y| <= table_half_size_m of the plane z = 0 in world.
struct AnalyticScene {
  bool table = true;
  double table_half_size_m = 0.6;
  std::array<uint8_t, 3> table_rgb = {128, 128, 128};
  int32_t table_id = 0;
  std::vector<AnalyticBox> boxes;
};

/// Ray-casts `scene` from a camera at X_WC (OpenCV axes: x right, y down, z forward). Fills depth_m
/// (z-depth of the nearest hit, +inf for none), rgb (object colour, black for none) and segmentation
/// (object id, -1 for none). Hits behind the camera or with the camera inside a box are ignored.
CameraImage RenderAnalyticScene(const AnalyticScene& scene, const std::string& name,
                                const Intrinsics& intrinsics, const Eigen::Isometry3d& X_WC);

}  // namespace difftop
