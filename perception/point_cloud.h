#pragma once
/// Depth images -> the processed point cloud a policy sees (Observation::points).
///
///   PointCloudConfig config = LoadYamlFile<PointCloudConfig>("task.yaml", "point_cloud");
///   PointCloudWorkspace ws;                       // one per env (or per thread); reused every step
///   PointCloudResult cloud;
///   const Eigen::Isometry3d X_FW = PoseOfWorldInFrame(config.frame, X_WB, X_WG);
///   ProcessPointCloud(obs.images, X_FW, config, &ws, &cloud);
///   if (cloud.empty) { /* record the episode as failed: "empty point cloud" */ }
///   obs.points = cloud.points;                    // (3 or 6) x config.num_points
///
/// Pipeline, in this order:
///  1. Back-project every selected camera (config.cameras, or all views when empty): pixel (u, v) with
///     z-depth d is the point d * ((u + 0.5 - cx) / fx, (v + 0.5 - cy) / fy, 1) in the camera frame C
///     (OpenCV axes). Pixels whose depth is not finite, <= 0 or > max_depth_m are skipped.
///  2. Transform to the target frame F: p_F = X_FW * X_WC * p_C, and fuse the cameras (in selection order,
///     each in row-major pixel order).
///  3. Crop (when config.crop): keep the points with crop_min_m <= p_F <= crop_max_m (inclusive, per axis).
///  4. Voxel grid (when voxel_size_m > 0), with pcl::VoxelGrid: the grid is aligned with F (voxel
///     (i, j, k) covers [i, i + 1) * voxel_size_m along x, etc.), and each occupied voxel yields one point,
///     the centroid of the points in it (its colour is the mean colour, truncated to 8 bits). So no two
///     output points come from the same voxel (a centroid of points on a voxel face can round onto the
///     face), but neighbours can be closer than voxel_size_m.
///     Why not pcl::ApproximateVoxelGrid: it keeps a fixed 512-entry hash of voxels and flushes a voxel
///     whenever another one collides with it, so one voxel can emit several points and its outputs are
///     partial centroids; VoxelGrid is exact, and costs ~0.13 ms on an 84x84 image (the difference of
///     pointcloud/stage_backproject_crop_voxel_84x84 and pointcloud/stage_backproject_crop_84x84).
///     At 84x84 a pixel covers ~1 cm of the table, so 5 mm voxels merge few points of one camera; they
///     matter when cameras are close or several are fused.
///  5. Farthest-point sampling to exactly num_points (perception/farthest_point_sampling.h: starts from the
///     point farthest from the centroid, ties to the lowest index; with fewer points than num_points the
///     FPS order is repeated cyclically). num_points = 0 keeps every point, in the order of step 4.
///
/// Frames: the caller supplies X_FW, the pose of the world in the target frame; PoseOfWorldInFrame()
/// builds it from config.frame and the robot poses. The crop box is expressed in F, so a config that
/// changes `frame` must also move the crop box.
///
/// Speed (one core of the project's 2-core AMD EPYC machine, -O3 -march=native, bench/pointcloud_bench.cc):
/// an 84x84 tabletop depth image (6800 valid pixels, 5300 in the crop box with the table kept) to 1024
/// points takes ~0.52 ms (back-projection and crop 0.02 ms, voxel grid 0.13 ms, FPS 0.35 ms); with the
/// default crop, which removes the table, 0.05 ms; 128x128 (12350 points) ~1.1 ms.
///
/// Thread-safety: all functions are reentrant; a PointCloudWorkspace must not be shared between threads.
/// This header uses Eigen and core types only (no PCL, no OpenCV), so policy/ may include it.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "core/limits.h"
#include "core/observation.h"
#include "core/yaml_io.h"

namespace difftop {

/// How to turn camera views into the policy's point cloud. Defaults suit the tabletop workspace: table
/// top at z = 0 in world, objects within ~0.3 m of the origin, cameras within ~1.5 m.
struct PointCloudConfig {
  /// Frame the points are expressed in: "world", "base" (robot base B) or "gripper" (gripper G).
  std::string frame = "world";
  /// Names of the cameras (CameraImage::name) to fuse; empty = every camera of the observation.
  std::vector<std::string> cameras;
  /// Keep only the points inside the axis-aligned box [crop_min_m, crop_max_m] of `frame`.
  bool crop = true;
  /// The default box holds the workspace above the table: it starts 5 mm above the table top, which
  /// removes the table plane, and reaches 0.6 m up to include the gripper.
  std::array<double, 3> crop_min_m = {-0.4, -0.4, 0.005};
  std::array<double, 3> crop_max_m = {0.4, 0.4, 0.6};
  /// Edge of the voxel grid's cubes, metres; 0 disables the voxel grid.
  double voxel_size_m = 0.005;
  /// Exactly this many output points (farthest-point sampling, padded by repetition); 0 keeps all.
  int num_points = 1024;
  /// Append rows r, g, b in [0, 1] (the pixel colours) to x, y, z.
  bool color = false;
  /// Drop pixels whose z-depth exceeds this (background, far table edge), metres.
  double max_depth_m = 2.0;

  /// Rows of the output: 3 (x, y, z) or 6 (x, y, z, r, g, b).
  int num_rows() const { return color ? 6 : 3; }

  template <class A>
  void Serialize(A* a) {
    a->Visit("frame", &frame, Constraint::OneOf({"world", "base", "gripper"}));
    a->Visit("cameras", &cameras);
    a->Visit("crop", &crop);
    a->Visit("crop_min_m", &crop_min_m, Constraint::Range(-limits::kMaxDepth, limits::kMaxDepth));
    a->Visit("crop_max_m", &crop_max_m, Constraint::Range(-limits::kMaxDepth, limits::kMaxDepth));
    a->Visit("voxel_size_m", &voxel_size_m, Constraint::Range(0.0, limits::kMaxLength));
    a->Visit("num_points", &num_points, Constraint::Range(0, limits::kMaxPoints));
    a->Visit("color", &color);
    a->Visit("max_depth_m", &max_depth_m, Constraint::Range(limits::kMinLength, limits::kMaxDepth));
    a->Require(Validate().empty(), Validate());
  }

  /// Checks that involve several fields; empty when valid, else what is wrong, e.g.
  /// "crop_min_m[2] = 0.5 must be < crop_max_m[2] = 0.1". Serialize() calls it, so a loaded config is
  /// valid; code that builds a config by hand may call it too.
  std::string Validate() const;
};

/// Counts along the pipeline and the status of one ProcessPointCloud() call.
struct PointCloudResult {
  /// num_rows() x N, N = num_points (or the number of points kept when num_points = 0): rows x, y, z in
  /// metres in the target frame, then r, g, b in [0, 1] when colour is on. Zeros when `empty`.
  Eigen::MatrixXf points;
  int num_raw = 0;      // valid depth pixels over the selected cameras (step 1)
  int num_cropped = 0;  // after the crop (== num_raw when crop is off)
  int num_voxels = 0;   // after the voxel grid (== num_cropped when it is off)
  /// No point survived steps 1-4 (nothing in view, everything cropped): a numerical failure that the env
  /// reports (e.g. as a failed episode with reason "empty point cloud"); `points` is then all zeros.
  bool empty = true;
};

/// Per-call scratch of ProcessPointCloud (point buffers, PCL clouds and filters). Created empty; grows on
/// first use and is then reused, so calls at the same image size do not reallocate our buffers (PCL's
/// VoxelGrid still allocates its own index vectors). Movable, not copyable.
class PointCloudWorkspace {
 public:
  PointCloudWorkspace();
  ~PointCloudWorkspace();
  PointCloudWorkspace(PointCloudWorkspace&&) noexcept;
  PointCloudWorkspace& operator=(PointCloudWorkspace&&) noexcept;

  struct Impl;  // defined in point_cloud.cc (holds PCL types)

 private:
  friend void ProcessPointCloud(const std::vector<CameraImage>& views, const Eigen::Isometry3d& X_FW,
                                const PointCloudConfig& config, PointCloudWorkspace* ws,
                                PointCloudResult* result);
  std::unique_ptr<Impl> impl_;
};

/// X_FW, the pose of the world W in frame F = `frame`: identity for "world", X_WB^-1 for "base", X_WG^-1
/// for "gripper" (X_WB: robot base in world, X_WG: gripper in world). Throws std::invalid_argument for
/// any other name, listing the valid ones.
Eigen::Isometry3d PoseOfWorldInFrame(const std::string& frame, const Eigen::Isometry3d& X_WB,
                                     const Eigen::Isometry3d& X_WG);

/// Back-projects one depth image to world points p_W (3 x M, metres), one column per pixel with a finite
/// depth in (0, max_depth_m], in row-major pixel order; step 1 of the pipeline above. If pixel_index is not
/// null it receives the pixel index v * width + u of each column. Throws std::invalid_argument when
/// depth_m does not hold width * height values.
Eigen::Matrix3Xf DepthToPoints(const CameraImage& image,
                               double max_depth_m = std::numeric_limits<double>::infinity(),
                               std::vector<int>* pixel_index = nullptr);

/// Runs the pipeline above on `views` with `config` (a valid one: see Validate()). X_FW maps world
/// coordinates to the target frame. Writes *result (reusing its storage). Throws std::invalid_argument when
/// a camera named in config.cameras is not among `views` (the message lists the views), when an image's
/// depth_m (or rgb, with colour on) does not match its intrinsics, or when `config` is invalid.
void ProcessPointCloud(const std::vector<CameraImage>& views, const Eigen::Isometry3d& X_FW,
                       const PointCloudConfig& config, PointCloudWorkspace* ws, PointCloudResult* result);

/// Convenience form returning a fresh result.
PointCloudResult ProcessPointCloud(const std::vector<CameraImage>& views, const Eigen::Isometry3d& X_FW,
                                   const PointCloudConfig& config, PointCloudWorkspace* ws);

/// Writes `points` (3 x N: x, y, z; or 6 x N: x, y, z, r, g, b in [0, 1]) as a binary PCD file (PCL
/// pcl::PointXYZ, or pcl::PointXYZRGB with colours rounded to 8 bits). Throws std::invalid_argument for
/// another row count and DataError ("<path>: ...") when the file cannot be written.
void SavePcd(const std::string& path, const Eigen::MatrixXf& points);

/// Reads a PCD file written by SavePcd (or any PCD with x, y, z and optionally rgb / rgba fields): 3 x N,
/// or 6 x N when it has colour (r, g, b in [0, 1]). Throws DataError when the file is missing or is not a
/// PCD file with x, y, z.
Eigen::MatrixXf LoadPcd(const std::string& path);

}  // namespace difftop
