#include "perception/analytic_scene.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace difftop {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Ray parameter s > 0 of the first entry of o + s * d into the box (slab method in the box frame), or +inf.
double IntersectBox(const AnalyticBox& box, const Eigen::Vector3d& o_W, const Eigen::Vector3d& d_W) {
  const Eigen::Isometry3d X_OW = box.X_WO.inverse();
  const Eigen::Vector3d o = X_OW * o_W;
  const Eigen::Vector3d d = X_OW.linear() * d_W;
  double t_enter = -kInf, t_exit = kInf;
  for (int i = 0; i < 3; ++i) {
    const double h = box.half_extents_m[i];
    if (d[i] == 0.0) {
      if (std::abs(o[i]) > h) return kInf;
      continue;
    }
    const double t1 = (-h - o[i]) / d[i], t2 = (h - o[i]) / d[i];
    t_enter = std::max(t_enter, std::min(t1, t2));
    t_exit = std::min(t_exit, std::max(t1, t2));
  }
  if (t_enter > t_exit || t_enter <= 0.0) return kInf;
  return t_enter;
}

}  // namespace

CameraImage RenderAnalyticScene(const AnalyticScene& scene, const std::string& name,
                                const Intrinsics& intrinsics, const Eigen::Isometry3d& X_WC) {
  CameraImage image;
  image.name = name;
  image.intrinsics = intrinsics;
  image.X_WC = X_WC;
  const int width = intrinsics.width, height = intrinsics.height;
  const std::size_t pixels = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  image.depth_m.assign(pixels, std::numeric_limits<float>::infinity());
  image.rgb.assign(3 * pixels, 0);
  image.segmentation.assign(pixels, -1);
  const Eigen::Vector3d o_W = X_WC.translation();
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      // Ray with unit z in the camera frame, so the ray parameter is the z-depth.
      const Eigen::Vector3d d_C((u + 0.5 - intrinsics.cx) / intrinsics.fx,
                                (v + 0.5 - intrinsics.cy) / intrinsics.fy, 1.0);
      const Eigen::Vector3d d_W = X_WC.linear() * d_C;
      double best = kInf;
      const std::array<uint8_t, 3>* rgb = nullptr;
      int32_t id = -1;
      if (scene.table && d_W.z() != 0.0) {
        const double s = -o_W.z() / d_W.z();
        const Eigen::Vector3d p = o_W + s * d_W;
        if (s > 0.0 && std::abs(p.x()) <= scene.table_half_size_m &&
            std::abs(p.y()) <= scene.table_half_size_m) {
          best = s;
          rgb = &scene.table_rgb;
          id = scene.table_id;
        }
      }
      for (const AnalyticBox& box : scene.boxes) {
        const double s = IntersectBox(box, o_W, d_W);
        if (s < best) {
          best = s;
          rgb = &box.rgb;
          id = box.id;
        }
      }
      if (rgb == nullptr) continue;
      const std::size_t i = static_cast<std::size_t>(v) * width + u;
      image.depth_m[i] = static_cast<float>(best);
      image.segmentation[i] = id;
      for (int c = 0; c < 3; ++c) image.rgb[3 * i + c] = (*rgb)[c];
    }
  }
  return image;
}

}  // namespace difftop
