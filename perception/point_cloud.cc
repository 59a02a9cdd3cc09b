#include "perception/point_cloud.h"

#include <pcl/PCLPointCloud2.h>
#include <pcl/conversions.h>
#include <pcl/exceptions.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <type_traits>

#include "core/errors.h"
#include "perception/farthest_point_sampling.h"

namespace difftop {

using yaml_internal::FormatDouble;

struct PointCloudWorkspace::Impl {
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz_fused{new pcl::PointCloud<pcl::PointXYZ>};
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz_voxels{new pcl::PointCloud<pcl::PointXYZ>};
  pcl::PointCloud<pcl::PointXYZRGB>::Ptr rgb_fused{new pcl::PointCloud<pcl::PointXYZRGB>};
  pcl::PointCloud<pcl::PointXYZRGB>::Ptr rgb_voxels{new pcl::PointCloud<pcl::PointXYZRGB>};
  pcl::VoxelGrid<pcl::PointXYZ> xyz_grid;
  pcl::VoxelGrid<pcl::PointXYZRGB> rgb_grid;
  std::vector<const CameraImage*> selected;
  std::vector<float> ray_x;  // (u + 0.5 - cx) / fx for each column of the current camera
  FpsWorkspace fps;
  std::vector<int> indices;

  template <class PointT>
  typename pcl::PointCloud<PointT>::Ptr& fused() {
    if constexpr (std::is_same_v<PointT, pcl::PointXYZ>) {
      return xyz_fused;
    } else {
      return rgb_fused;
    }
  }
  template <class PointT>
  typename pcl::PointCloud<PointT>::Ptr& voxels() {
    if constexpr (std::is_same_v<PointT, pcl::PointXYZ>) {
      return xyz_voxels;
    } else {
      return rgb_voxels;
    }
  }
  template <class PointT>
  pcl::VoxelGrid<PointT>& grid() {
    if constexpr (std::is_same_v<PointT, pcl::PointXYZ>) {
      return xyz_grid;
    } else {
      return rgb_grid;
    }
  }
};

PointCloudWorkspace::PointCloudWorkspace() = default;
PointCloudWorkspace::~PointCloudWorkspace() = default;
PointCloudWorkspace::PointCloudWorkspace(PointCloudWorkspace&&) noexcept = default;
PointCloudWorkspace& PointCloudWorkspace::operator=(PointCloudWorkspace&&) noexcept = default;

namespace {

void CheckImage(const CameraImage& image, bool need_rgb, const char* caller) {
  const Intrinsics& k = image.intrinsics;
  if (k.width < 0 || k.height < 0) {
    throw std::invalid_argument(std::string(caller) + ": camera '" + image.name + "' has a negative image size");
  }
  const std::size_t pixels = static_cast<std::size_t>(k.width) * static_cast<std::size_t>(k.height);
  if (image.depth_m.size() != pixels) {
    throw std::invalid_argument(std::string(caller) + ": camera '" + image.name + "': depth_m has " +
                                std::to_string(image.depth_m.size()) + " values, expected width * height = " +
                                std::to_string(pixels));
  }
  if (need_rgb && image.rgb.size() != 3 * pixels) {
    throw std::invalid_argument(std::string(caller) + ": camera '" + image.name + "': rgb has " +
                                std::to_string(image.rgb.size()) + " values, expected width * height * 3 = " +
                                std::to_string(3 * pixels) + " (colour is on)");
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
        throw std::invalid_argument("ProcessPointCloud: camera '" + name + "' is not in the observation (views: " +
                                    (names.empty() ? std::string("none") : names) + ")");
      }
      selected->push_back(found);
    }
  }
  for (const CameraImage* view : *selected) CheckImage(*view, config.color, "ProcessPointCloud");
}

template <class PointT>
void Run(const Eigen::Isometry3d& X_FW, const PointCloudConfig& config, PointCloudWorkspace::Impl* w,
         PointCloudResult* result) {
  constexpr bool kColor = std::is_same_v<PointT, pcl::PointXYZRGB>;
  pcl::PointCloud<PointT>& fused = *w->fused<PointT>();
  fused.clear();
  const float lo_x = static_cast<float>(config.crop_min_m[0]), hi_x = static_cast<float>(config.crop_max_m[0]);
  const float lo_y = static_cast<float>(config.crop_min_m[1]), hi_y = static_cast<float>(config.crop_max_m[1]);
  const float lo_z = static_cast<float>(config.crop_min_m[2]), hi_z = static_cast<float>(config.crop_max_m[2]);
  const bool crop = config.crop;
  int num_raw = 0;
  for (const CameraImage* view : w->selected) {
    const uint8_t* rgb = view->rgb.data();
    num_raw += BackProject(*view, X_FW * view->X_WC, config.max_depth_m, &w->ray_x,
                           [&](float x, float y, float z, int pixel) {
                             if (crop && !(x >= lo_x && x <= hi_x && y >= lo_y && y <= hi_y && z >= lo_z &&
                                           z <= hi_z)) {
                               return;
                             }
                             PointT p;
                             p.x = x;
                             p.y = y;
                             p.z = z;
                             if constexpr (kColor) {
                               p.r = rgb[3 * pixel + 0];
                               p.g = rgb[3 * pixel + 1];
                               p.b = rgb[3 * pixel + 2];
                               p.a = 255;
                             }
                             fused.push_back(p);
                           });
  }
  fused.is_dense = true;  // every point is finite
  result->num_raw = num_raw;
  result->num_cropped = static_cast<int>(fused.size());
  const int rows = config.num_rows();
  if (fused.empty()) {
    result->num_voxels = 0;
    result->empty = true;
    result->points.setZero(rows, config.num_points);
    return;
  }

  const pcl::PointCloud<PointT>* cloud = &fused;
  if (config.voxel_size_m > 0.0) {
    pcl::VoxelGrid<PointT>& grid = w->grid<PointT>();
    const float leaf = static_cast<float>(config.voxel_size_m);
    grid.setLeafSize(leaf, leaf, leaf);
    grid.setInputCloud(w->fused<PointT>());
    grid.filter(*w->voxels<PointT>());
    cloud = w->voxels<PointT>().get();
  }
  const int n = static_cast<int>(cloud->size());
  result->num_voxels = n;

  if (config.num_points > 0) {
    // PCL points store x, y, z as their first three floats, sizeof(PointT) / 4 floats apart.
    const Eigen::Map<const Eigen::Matrix3Xf, 0, Eigen::OuterStride<>> xyz(
        (*cloud)[0].data, 3, n, Eigen::OuterStride<>(sizeof(PointT) / sizeof(float)));
    FarthestPointSample(xyz, config.num_points, &w->fps, &w->indices);
  } else {
    w->indices.resize(n);
    std::iota(w->indices.begin(), w->indices.end(), 0);
  }

  const int cols = static_cast<int>(w->indices.size());
  result->points.resize(rows, cols);
  for (int j = 0; j < cols; ++j) {
    const PointT& p = (*cloud)[w->indices[j]];
    float* out = result->points.col(j).data();
    out[0] = p.x;
    out[1] = p.y;
    out[2] = p.z;
    if constexpr (kColor) {
      constexpr float kScale = 1.0f / 255.0f;
      out[3] = p.r * kScale;
      out[4] = p.g * kScale;
      out[5] = p.b * kScale;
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
      if (cameras[j] == cameras[i]) return "cameras[" + std::to_string(i) + "] = '" + cameras[i] + "' is listed twice";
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
      return "voxel_size_m = " + FormatDouble(voxel_size_m) + " is too small for the crop box: " +
             FormatDouble(voxels) + " voxels exceed pcl::VoxelGrid's limit of 2^31 - 1";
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
  if (config.color) {
    Run<pcl::PointXYZRGB>(X_FW, config, w, result);
  } else {
    Run<pcl::PointXYZ>(X_FW, config, w, result);
  }
}

PointCloudResult ProcessPointCloud(const std::vector<CameraImage>& views, const Eigen::Isometry3d& X_FW,
                                   const PointCloudConfig& config, PointCloudWorkspace* ws) {
  PointCloudResult result;
  ProcessPointCloud(views, X_FW, config, ws, &result);
  return result;
}

void SavePcd(const std::string& path, const Eigen::MatrixXf& points) {
  if (points.rows() != 3 && points.rows() != 6) {
    throw std::invalid_argument("SavePcd: points has " + std::to_string(points.rows()) +
                                " rows, expected 3 (x, y, z) or 6 (x, y, z, r, g, b)");
  }
  const int n = static_cast<int>(points.cols());
  const auto to_byte = [](float c) {
    return static_cast<uint8_t>(std::lround(std::clamp(c, 0.0f, 1.0f) * 255.0f));
  };
  int status = 0;
  try {
    if (points.rows() == 3) {
      pcl::PointCloud<pcl::PointXYZ> cloud;
      cloud.resize(n);
      for (int i = 0; i < n; ++i) cloud[i] = pcl::PointXYZ(points(0, i), points(1, i), points(2, i));
      cloud.is_dense = points.allFinite();
      status = pcl::io::savePCDFileBinary(path, cloud);
    } else {
      pcl::PointCloud<pcl::PointXYZRGB> cloud;
      cloud.resize(n);
      for (int i = 0; i < n; ++i) {
        pcl::PointXYZRGB& p = cloud[i];
        p.x = points(0, i);
        p.y = points(1, i);
        p.z = points(2, i);
        p.r = to_byte(points(3, i));
        p.g = to_byte(points(4, i));
        p.b = to_byte(points(5, i));
        p.a = 255;
      }
      cloud.is_dense = points.topRows(3).allFinite();
      status = pcl::io::savePCDFileBinary(path, cloud);
    }
  } catch (const pcl::PCLException& e) {
    throw DataError({path, 0, 0}, std::string("cannot write PCD file: ") + e.what());
  }
  if (status != 0) throw DataError({path, 0, 0}, "cannot write PCD file (PCL status " + std::to_string(status) + ")");
}

Eigen::MatrixXf LoadPcd(const std::string& path) {
  if (!std::filesystem::is_regular_file(path)) throw DataError({path, 0, 0}, "PCD file not found");
  pcl::PCLPointCloud2 blob;
  int status = 0;
  try {
    status = pcl::io::loadPCDFile(path, blob);
  } catch (const pcl::PCLException& e) {
    throw DataError({path, 0, 0}, std::string("not a readable PCD file: ") + e.what());
  }
  if (status != 0) throw DataError({path, 0, 0}, "not a readable PCD file (PCL status " + std::to_string(status) + ")");
  bool has_x = false, has_y = false, has_z = false, has_rgb = false;
  for (const pcl::PCLPointField& f : blob.fields) {
    has_x = has_x || f.name == "x";
    has_y = has_y || f.name == "y";
    has_z = has_z || f.name == "z";
    has_rgb = has_rgb || f.name == "rgb" || f.name == "rgba";
  }
  if (!(has_x && has_y && has_z)) throw DataError({path, 0, 0}, "PCD file has no x, y, z fields");
  Eigen::MatrixXf points;
  if (has_rgb) {
    pcl::PointCloud<pcl::PointXYZRGB> cloud;
    pcl::fromPCLPointCloud2(blob, cloud);
    points.resize(6, static_cast<Eigen::Index>(cloud.size()));
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      const pcl::PointXYZRGB& p = cloud[i];
      points.col(static_cast<Eigen::Index>(i)) << p.x, p.y, p.z, p.r / 255.0f, p.g / 255.0f, p.b / 255.0f;
    }
  } else {
    pcl::PointCloud<pcl::PointXYZ> cloud;
    pcl::fromPCLPointCloud2(blob, cloud);
    points.resize(3, static_cast<Eigen::Index>(cloud.size()));
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      points.col(static_cast<Eigen::Index>(i)) << cloud[i].x, cloud[i].y, cloud[i].z;
    }
  }
  return points;
}

}  // namespace difftop
