#include "perception/point_cloud.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "perception/farthest_point_sampling.h"
#include "perception/pcl_bridge.h"

namespace difftop {

using yaml_internal::FormatDouble;

struct PointCloudWorkspace::Impl {
  std::vector<const CameraImage*> selected;
  std::vector<float> ray_x;  // (u + 0.5 - cx) / fx for each column of the current camera
  // Points after steps 1-3 at the front, `stride` floats each (x, y, z[, r, g, b as 0..255]); sized for
  // every pixel of the selected cameras, so it only grows.
  std::vector<float> fused;
  std::vector<float> voxels;           // after step 4, same layout, exactly the voxel points
  pcl_bridge::VoxelGridStatePtr grid;  // created on first use
  FpsWorkspace fps;
  std::vector<int> indices;
};

PointCloudWorkspace::PointCloudWorkspace() = default;
PointCloudWorkspace::~PointCloudWorkspace() = default;
PointCloudWorkspace::PointCloudWorkspace(PointCloudWorkspace&&) noexcept = default;
PointCloudWorkspace& PointCloudWorkspace::operator=(PointCloudWorkspace&&) noexcept = default;

namespace {

void CheckImage(const CameraImage& image, bool need_rgb, const char* caller) {
  const Intrinsics& k = image.intrinsics;
  if (k.width < 0 || k.height < 0) {
    throw std::invalid_argument(std::string(caller) + ": camera '" + image.name +
                                "' has a negative image size");
  }
  const std::size_t pixels = static_cast<std::size_t>(k.width) * static_cast<std::size_t>(k.height);
  if (image.depth_m.size() != pixels) {
    throw std::invalid_argument(std::string(caller) + ": camera '" + image.name + "': depth_m has " +
                                std::to_string(image.depth_m.size()) +
                                " values, expected width * height = " + std::to_string(pixels));
  }
  if (need_rgb && image.rgb.size() != 3 * pixels) {
    throw std::invalid_argument(
        std::string(caller) + ": camera '" + image.name + "': rgb has " + std::to_string(image.rgb.size()) +
        " values, expected width * height * 3 = " + std::to_string(3 * pixels) + " (colour is on)");
  }
  if (pixels > 0 && !(k.fx > 0.0 && k.fy > 0.0)) {
    throw std::invalid_argument(std::string(caller) + ": camera '" + image.name +
                                "': intrinsics fx and fy must be > 0");
  }
}

// Step 1 and 2 of the pipeline for one camera: calls emit(x, y, z, pixel) with p_F = X_FC * p_C for every
// pixel whose depth is in (0, max_depth_m] and finite. Returns the number of such pixels.
template <class Emit>
int BackProject(const CameraImage& image, const Eigen::Isometry3d& X_FC, double max_depth_m,
                std::vector<float>* ray_x, Emit&& emit) {
  const Intrinsics& k = image.intrinsics;
  const int width = k.width, height = k.height;
  ray_x->resize(width);
  for (int u = 0; u < width; ++u) (*ray_x)[u] = static_cast<float>((u + 0.5 - k.cx) / k.fx);
  const Eigen::Matrix3f R = X_FC.linear().cast<float>();
  const Eigen::Vector3f t = X_FC.translation().cast<float>();
  // Excludes +inf and NaN as well: z > 0 && z <= limit is false for both.
  const float limit = static_cast<float>(std::min<double>(max_depth_m, std::numeric_limits<float>::max()));
  int count = 0;
  for (int v = 0; v < height; ++v) {
    const float ray_y = static_cast<float>((v + 0.5 - k.cy) / k.fy);
    // p_F = R * z * (ray_x, ray_y, 1) + t = z * (ray_x * R.col(0) + row) + t
    const Eigen::Vector3f row = ray_y * R.col(1) + R.col(2);
    const float* depth = image.depth_m.data() + static_cast<std::size_t>(v) * width;
    for (int u = 0; u < width; ++u) {
      const float z = depth[u];
      if (!(z > 0.0f && z <= limit)) continue;
      const Eigen::Vector3f p = z * ((*ray_x)[u] * R.col(0) + row) + t;
      emit(p.x(), p.y(), p.z(), v * width + u);
      ++count;
    }
  }
  return count;
}

void SelectCameras(const std::vector<CameraImage>& views, const PointCloudConfig& config,
                   std::vector<const CameraImage*>* selected) {
  selected->clear();
  if (config.cameras.empty()) {
    for (const CameraImage& view : views) selected->push_back(&view);
  } else {
    for (const std::string& name : config.cameras) {
      const CameraImage* found = nullptr;
      for (const CameraImage& view : views) {
        if (view.name == name) found = &view;
      }
      if (found == nullptr) {
        std::string names;
        for (const CameraImage& view : views) names += (names.empty() ? "'" : ", '") + view.name + "'";
        throw std::invalid_argument(
            "ProcessPointCloud: camera '" + name +
            "' is not in the observation (views: " + (names.empty() ? std::string("none") : names) + ")");
      }
      selected->push_back(found);
    }
  }
  for (const CameraImage* view : *selected) CheckImage(*view, config.color, "ProcessPointCloud");
}

void Run(const Eigen::Isometry3d& X_FW, const PointCloudConfig& config, PointCloudWorkspace::Impl* w,
         PointCloudResult* result) {
  const bool color = config.color;
  const int stride = color ? 6 : 3;
  std::size_t max_points = 0;
  for (const CameraImage* view : w->selected) max_points += view->depth_m.size();
  if (w->fused.size() < stride * max_points) w->fused.resize(stride * max_points);
  float* out = w->fused.data();
  const float lo_x = static_cast<float>(config.crop_min_m[0]),
              hi_x = static_cast<float>(config.crop_max_m[0]);
  const float lo_y = static_cast<float>(config.crop_min_m[1]),
              hi_y = static_cast<float>(config.crop_max_m[1]);
  const float lo_z = static_cast<float>(config.crop_min_m[2]),
              hi_z = static_cast<float>(config.crop_max_m[2]);
  const bool crop = config.crop;
  int num_raw = 0;
  for (const CameraImage* view : w->selected) {
    const uint8_t* rgb = view->rgb.data();
    num_raw += BackProject(
        *view, X_FW * view->X_WC, config.max_depth_m, &w->ray_x, [&](float x, float y, float z, int pixel) {
          if (crop && !(x >= lo_x && x <= hi_x && y >= lo_y && y <= hi_y && z >= lo_z && z <= hi_z)) {
            return;
          }
          out[0] = x;
          out[1] = y;
          out[2] = z;
          if (color) {
            out[3] = rgb[3 * pixel + 0];
            out[4] = rgb[3 * pixel + 1];
            out[5] = rgb[3 * pixel + 2];
          }
          out += stride;
        });
  }
  const int num_cropped = static_cast<int>((out - w->fused.data()) / stride);
  result->num_raw = num_raw;
  result->num_cropped = num_cropped;
  const int rows = config.num_rows();
  if (num_cropped == 0) {
    result->num_voxels = 0;
    result->empty = true;
    result->points.setZero(rows, config.num_points);
    return;
  }

  const float* cloud = w->fused.data();
  int n = num_cropped;
  if (config.voxel_size_m > 0.0) {
    if (!w->grid) w->grid = pcl_bridge::NewVoxelGridState();
    pcl_bridge::VoxelGridFilter(w->fused.data(), num_cropped, stride, static_cast<float>(config.voxel_size_m),
                                w->grid.get(), &w->voxels);
    cloud = w->voxels.data();
    n = static_cast<int>(w->voxels.size()) / stride;
  }
  result->num_voxels = n;

  if (config.num_points > 0) {
    const Eigen::Map<const Eigen::Matrix3Xf, 0, Eigen::OuterStride<>> xyz(cloud, 3, n,
                                                                          Eigen::OuterStride<>(stride));
    FarthestPointSample(xyz, config.num_points, &w->fps, &w->indices);
  } else {
    w->indices.resize(n);
    std::iota(w->indices.begin(), w->indices.end(), 0);
  }

  const int cols = static_cast<int>(w->indices.size());
  result->points.resize(rows, cols);
  for (int j = 0; j < cols; ++j) {
    const float* p = cloud + static_cast<std::size_t>(stride) * w->indices[j];
    float* q = result->points.col(j).data();
    q[0] = p[0];
    q[1] = p[1];
    q[2] = p[2];
    if (color) {
      q[3] = p[3] / 255.0f;
      q[4] = p[4] / 255.0f;
      q[5] = p[5] / 255.0f;
    }
  }
  result->empty = false;
}

}  // namespace

std::string PointCloudConfig::Validate() const {
  if (frame != "world" && frame != "base" && frame != "gripper") {
    return "frame = '" + frame + "': expected one of: world, base, gripper";
  }
  for (std::size_t i = 0; i < cameras.size(); ++i) {
    if (cameras[i].empty()) return "cameras[" + std::to_string(i) + "] is empty: expected a camera name";
    for (std::size_t j = 0; j < i; ++j) {
      if (cameras[j] == cameras[i])
        return "cameras[" + std::to_string(i) + "] = '" + cameras[i] + "' is listed twice";
    }
  }
  for (int i = 0; i < 3; ++i) {
    if (!(crop_min_m[i] < crop_max_m[i])) {
      const std::string a = std::to_string(i);
      return "crop_min_m[" + a + "] = " + FormatDouble(crop_min_m[i]) + " must be < crop_max_m[" + a +
             "] = " + FormatDouble(crop_max_m[i]);
    }
  }
  if (!(voxel_size_m >= 0.0)) return "voxel_size_m = " + FormatDouble(voxel_size_m) + ": expected >= 0";
  if (num_points < 0) return "num_points = " + std::to_string(num_points) + ": expected >= 0";
  if (!(max_depth_m > 0.0)) return "max_depth_m = " + FormatDouble(max_depth_m) + ": expected > 0";
  if (crop && voxel_size_m > 0.0) {
    // pcl::VoxelGrid numbers voxels with 32-bit integers and silently skips filtering when the box holds
    // more than 2^31 - 1 of them.
    double voxels = 1.0;
    bool finite = true;
    for (int i = 0; i < 3; ++i) {
      const double extent = crop_max_m[i] - crop_min_m[i];
      finite = finite && std::isfinite(extent);
      voxels *= std::floor(extent / voxel_size_m) + 1.0;
    }
    if (finite && voxels > static_cast<double>(std::numeric_limits<int32_t>::max())) {
      return "voxel_size_m = " + FormatDouble(voxel_size_m) +
             " is too small for the crop box: " + FormatDouble(voxels) +
             " voxels exceed pcl::VoxelGrid's limit of 2^31 - 1";
    }
  }
  return "";
}

Eigen::Isometry3d PoseOfWorldInFrame(const std::string& frame, const Eigen::Isometry3d& X_WB,
                                     const Eigen::Isometry3d& X_WG) {
  if (frame == "world") return Eigen::Isometry3d::Identity();
  if (frame == "base") return X_WB.inverse();
  if (frame == "gripper") return X_WG.inverse();
  throw std::invalid_argument("PoseOfWorldInFrame: unknown frame '" + frame +
                              "' (valid: world, base, gripper)");
}

Eigen::Matrix3Xf DepthToPoints(const CameraImage& image, double max_depth_m, std::vector<int>* pixel_index) {
  CheckImage(image, false, "DepthToPoints");
  Eigen::Matrix3Xf p_W(3, image.depth_m.size());
  if (pixel_index != nullptr) pixel_index->clear();
  std::vector<float> ray_x;
  int count = 0;
  BackProject(image, image.X_WC, max_depth_m, &ray_x, [&](float x, float y, float z, int pixel) {
    p_W.col(count++) = Eigen::Vector3f(x, y, z);
    if (pixel_index != nullptr) pixel_index->push_back(pixel);
  });
  p_W.conservativeResize(3, count);
  return p_W;
}

void ProcessPointCloud(const std::vector<CameraImage>& views, const Eigen::Isometry3d& X_FW,
                       const PointCloudConfig& config, PointCloudWorkspace* ws, PointCloudResult* result) {
  if (const std::string error = config.Validate(); !error.empty()) {
    throw std::invalid_argument("ProcessPointCloud: invalid PointCloudConfig: " + error);
  }
  if (!ws->impl_) ws->impl_ = std::make_unique<PointCloudWorkspace::Impl>();
  PointCloudWorkspace::Impl* w = ws->impl_.get();
  SelectCameras(views, config, &w->selected);
  Run(X_FW, config, w, result);
}

PointCloudResult ProcessPointCloud(const std::vector<CameraImage>& views, const Eigen::Isometry3d& X_FW,
                                   const PointCloudConfig& config, PointCloudWorkspace* ws) {
  PointCloudResult result;
  ProcessPointCloud(views, X_FW, config, ws, &result);
  return result;
}

void SavePcd(const std::string& path, const Eigen::MatrixXf& points) {
  const int rows = static_cast<int>(points.rows());
  if (rows != 3 && rows != 6) {
    throw std::invalid_argument("SavePcd: points has " + std::to_string(rows) +
                                " rows, expected 3 (x, y, z) or 6 (x, y, z, r, g, b)");
  }
  std::vector<float> data(points.data(),
                          points.data() + points.size());  // column-major: one point per column
  if (rows == 6) {
    for (Eigen::Index j = 0; j < points.cols(); ++j) {
      for (int c = 3; c < 6; ++c) data[6 * j + c] = std::round(std::clamp(points(c, j), 0.0f, 1.0f) * 255.0f);
    }
  }
  pcl_bridge::SavePcdBinary(path, data, rows);
}

Eigen::MatrixXf LoadPcd(const std::string& path) {
  std::vector<float> data;
  const int stride = pcl_bridge::LoadPcd(path, &data);
  const Eigen::Index n = static_cast<Eigen::Index>(data.size() / stride);
  Eigen::MatrixXf points = Eigen::Map<const Eigen::MatrixXf>(data.data(), stride, n);
  if (stride == 6) points.bottomRows(3) /= 255.0f;
  return points;
}

}  // namespace difftop
