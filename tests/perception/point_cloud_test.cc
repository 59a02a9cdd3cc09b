#include "perception/point_cloud.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <set>
#include <tuple>

#include "core/errors.h"
#include "core/rng.h"
#include "core/yaml_io.h"
#include "perception/analytic_scene.h"
#include "perception/farthest_point_sampling.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

constexpr float kInfF = std::numeric_limits<float>::infinity();

Eigen::Isometry3d Pose(const Eigen::Vector3d& p, const Eigen::Matrix3d& R) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = R;
  X.translation() = p;
  return X;
}
Eigen::Matrix3d RotZ(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }
Eigen::Matrix3d RotX(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix(); }

// A 8 x 6 x 8 cm box resting on the table, yawed by 30 degrees.
AnalyticBox TestBox() {
  AnalyticBox box;
  box.X_WO = Pose({0.05, -0.03, 0.04}, RotZ(M_PI / 6.0));
  box.half_extents_m = {0.04, 0.03, 0.04};
  box.rgb = {200, 40, 30};
  box.id = 7;
  return box;
}

AnalyticScene TestScene() {
  AnalyticScene scene;
  scene.boxes.push_back(TestBox());
  return scene;
}

const Intrinsics kIntrinsics = Intrinsics::FromFov(128, 128, 50.0);

CameraImage ObliqueView(const AnalyticScene& scene) {
  return RenderAnalyticScene(scene, "oblique", kIntrinsics, LookAt({0.32, -0.26, 0.38}, {0.05, -0.03, 0.03}));
}
// Straight above the box centre: only the top face of the box is visible.
CameraImage TopView(const AnalyticScene& scene) {
  return RenderAnalyticScene(scene, "top", kIntrinsics,
                             LookAt({0.05, -0.03, 0.6}, {0.05, -0.03, 0.0}, Eigen::Vector3d::UnitX()));
}

// Non-trivial robot poses: base B behind the table, gripper G pointing down above it.
const Eigen::Isometry3d kX_WB = Pose({-0.45, 0.2, 0.0}, RotZ(0.6));
const Eigen::Isometry3d kX_WG = Pose({0.1, 0.05, 0.35}, RotX(M_PI) * RotZ(0.4));

// Everything off: every valid pixel, in pixel order.
PointCloudConfig KeepAllConfig() {
  PointCloudConfig config;
  config.crop = false;
  config.voxel_size_m = 0.0;
  config.num_points = 0;
  return config;
}

// Distance from p_B (box frame) to the box surface, and whether it is inside the box grown by tol.
double DistanceToSurface(const Eigen::Vector3d& p_B, const Eigen::Vector3d& h) {
  return (h - p_B.cwiseAbs()).minCoeff() >= 0.0 ? (h - p_B.cwiseAbs()).minCoeff()
                                                : (p_B.cwiseAbs() - h).cwiseMax(0.0).norm();
}

Eigen::Vector3d Col(const Eigen::MatrixXf& m, int j) { return m.col(j).head<3>().cast<double>(); }

double MinPairwiseDistance(const Eigen::Matrix3Xf& p, const std::vector<int>& idx) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t a = 0; a < idx.size(); ++a) {
    for (std::size_t b = a + 1; b < idx.size(); ++b) {
      best = std::min(best, static_cast<double>((p.col(idx[a]) - p.col(idx[b])).norm()));
    }
  }
  return best;
}

Eigen::Matrix3Xf RandomPoints(int n, uint64_t seed) {
  Rng rng(seed);
  Eigen::Matrix3Xf p(3, n);
  for (int i = 0; i < n; ++i) {
    p.col(i) << rng.Uniform(-0.3, 0.3), rng.Uniform(-0.3, 0.3), rng.Uniform(0.0, 0.2);
  }
  return p;
}

// Plain reference FPS in float with the documented rules, written independently of the vectorized code.
std::vector<int> ReferenceFps(const Eigen::Matrix3Xf& p, int count, int start) {
  const int n = static_cast<int>(p.cols());
  std::vector<float> d(n, std::numeric_limits<float>::max());
  std::vector<bool> chosen(n, false);
  std::vector<int> out = {start};
  chosen[start] = true;
  while (static_cast<int>(out.size()) < count) {
    const Eigen::Vector3f q = p.col(out.back());
    int best = -1;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3f e = p.col(i) - q;
      d[i] = std::min(d[i], e.x() * e.x() + e.y() * e.y() + e.z() * e.z());
      if (!chosen[i] && (best < 0 || d[i] > d[best])) best = i;
    }
    chosen[best] = true;
    out.push_back(best);
  }
  return out;
}

// --- Back-projection ---------------------------------------------------------------------------------

TEST(DepthToPoints, PixelCentreRaysOnAPlaneSeenFromAbove) {
  AnalyticScene scene;  // table only
  const double height = 0.5;
  const Intrinsics k = Intrinsics::FromFov(16, 12, 60.0);
  CameraImage view = RenderAnalyticScene(
      scene, "top", k, LookAt({0.0, 0.0, height}, {0.0, 0.0, 0.0}, Eigen::Vector3d::UnitY()));
  // With this LookAt, x_C = x_W and y_C = -y_W: pixel (u, v) sees (a_u * h, -b_v * h, 0).
  std::vector<int> pixels;
  const Eigen::Matrix3Xf p_W = DepthToPoints(view, 10.0, &pixels);
  ASSERT_EQ(p_W.cols(), 16 * 12);
  for (int v = 0; v < 12; ++v) {
    for (int u = 0; u < 16; ++u) {
      const int i = v * 16 + u;
      EXPECT_EQ(pixels[i], i);
      EXPECT_NEAR(p_W(0, i), (u + 0.5 - k.cx) / k.fx * height, 1e-6);
      EXPECT_NEAR(p_W(1, i), -(v + 0.5 - k.cy) / k.fy * height, 1e-6);
      EXPECT_NEAR(p_W(2, i), 0.0, 1e-6);
    }
  }
  // Invalid depths are skipped: +inf (no hit), NaN, 0, negative, and beyond max_depth_m.
  view.depth_m[0] = kInfF;
  view.depth_m[1] = std::numeric_limits<float>::quiet_NaN();
  view.depth_m[2] = 0.0f;
  view.depth_m[3] = -1.0f;
  view.depth_m[4] = 3.0f;
  EXPECT_EQ(DepthToPoints(view, 2.0, &pixels).cols(), 16 * 12 - 5);
  EXPECT_EQ(pixels.front(), 5);
  EXPECT_EQ(DepthToPoints(view).cols(), 16 * 12 - 4);  // no depth limit: only the 3.0 m pixel returns
}

TEST(DepthToPoints, ObliqueViewLandsOnTheSceneSurfaces) {
  const AnalyticScene scene = TestScene();
  const CameraImage view = ObliqueView(scene);
  std::vector<int> pixels;
  const Eigen::Matrix3Xf p_W = DepthToPoints(view, 10.0, &pixels);
  const AnalyticBox box = TestBox();
  int on_box = 0;
  for (int i = 0; i < p_W.cols(); ++i) {
    const Eigen::Vector3d p = p_W.col(i).cast<double>();
    if (view.segmentation[pixels[i]] == box.id) {
      EXPECT_LT(DistanceToSurface(box.X_WO.inverse() * p, box.half_extents_m), 1e-5);
      ++on_box;
    } else {
      EXPECT_NEAR(p.z(), 0.0, 1e-5);
    }
  }
  EXPECT_GT(on_box, 500);
}

TEST(DepthToPoints, WrongDepthSizeThrows) {
  CameraImage view = ObliqueView(TestScene());
  view.depth_m.pop_back();
  try {
    DepthToPoints(view);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("depth_m has 16383 values, expected width * height = 16384"));
  }
}

// --- Frames ------------------------------------------------------------------------------------------

TEST(PoseOfWorldInFrame, PicksTheInverseRobotPose) {
  const auto distance_to_identity = [](const Eigen::Isometry3d& X) {
    return (X.matrix() - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff();
  };
  EXPECT_EQ(distance_to_identity(PoseOfWorldInFrame("world", kX_WB, kX_WG)), 0.0);
  EXPECT_LT(distance_to_identity(PoseOfWorldInFrame("base", kX_WB, kX_WG) * kX_WB), 1e-12);
  EXPECT_LT(distance_to_identity(PoseOfWorldInFrame("gripper", kX_WB, kX_WG) * kX_WG), 1e-12);
  try {
    PoseOfWorldInFrame("camera", kX_WB, kX_WG);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("unknown frame 'camera' (valid: world, base, gripper)"));
  }
}

class FrameTest : public ::testing::TestWithParam<std::string> {};

// The box appears where it is in every frame: its points lie on its faces, and the visible part (the top
// face, seen from straight above) has the right bounding box in F.
TEST_P(FrameTest, BoxShowsUpWhereItIs) {
  const std::string frame = GetParam();
  const AnalyticScene scene = TestScene();
  const AnalyticBox box = TestBox();
  const Eigen::Isometry3d X_FW = PoseOfWorldInFrame(frame, kX_WB, kX_WG);
  const Eigen::Isometry3d X_WF = X_FW.inverse();
  const Eigen::Isometry3d X_OW = box.X_WO.inverse();
  PointCloudConfig config = KeepAllConfig();
  config.frame = frame;
  PointCloudWorkspace ws;

  // Oblique view: every point above the table lies on the box surface; the table points at z_W = 0.
  const CameraImage oblique = ObliqueView(scene);
  const PointCloudResult a = ProcessPointCloud({oblique}, X_FW, config, &ws);
  ASSERT_FALSE(a.empty);
  int box_points = 0;
  for (int j = 0; j < a.points.cols(); ++j) {
    const Eigen::Vector3d p_W = X_WF * Col(a.points, j);
    if (std::abs(p_W.z()) < 1e-5) continue;  // on the table
    EXPECT_LT(DistanceToSurface(X_OW * p_W, box.half_extents_m), 1e-5) << frame << " point " << j;
    ++box_points;
  }
  const int box_pixels =
      static_cast<int>(std::count(oblique.segmentation.begin(), oblique.segmentation.end(), box.id));
  EXPECT_GT(box_points, 500);
  EXPECT_LE(box_points, box_pixels);
  EXPECT_GT(box_points, 0.95 * box_pixels);

  // Top view: the visible part is the top face; compare bounding boxes in F.
  const PointCloudResult b = ProcessPointCloud({TopView(scene)}, X_FW, config, &ws);
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = -lo;
  for (int j = 0; j < b.points.cols(); ++j) {
    const Eigen::Vector3d p_F = Col(b.points, j);
    if ((X_WF * p_F).z() < 1e-3) continue;
    EXPECT_NEAR((X_OW * (X_WF * p_F)).z(), box.half_extents_m.z(), 1e-5);  // on the top face
    lo = lo.cwiseMin(p_F);
    hi = hi.cwiseMax(p_F);
  }
  Eigen::Vector3d expected_lo = Eigen::Vector3d::Constant(1e9), expected_hi = -expected_lo;
  for (const double sx : {-1.0, 1.0}) {
    for (const double sy : {-1.0, 1.0}) {
      const Eigen::Vector3d corner_O(sx * box.half_extents_m.x(), sy * box.half_extents_m.y(),
                                     box.half_extents_m.z());
      const Eigen::Vector3d corner_F = X_FW * (box.X_WO * corner_O);
      expected_lo = expected_lo.cwiseMin(corner_F);
      expected_hi = expected_hi.cwiseMax(corner_F);
    }
  }
  // One pixel at 0.52 m with a 50 degree field of view over 128 pixels is 3.8 mm.
  const double tolerance_m = 0.006;
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(lo[i], expected_lo[i], tolerance_m) << frame << " axis " << i;
    EXPECT_NEAR(hi[i], expected_hi[i], tolerance_m) << frame << " axis " << i;
  }
}

INSTANTIATE_TEST_SUITE_P(AllFrames, FrameTest, ::testing::Values("world", "base", "gripper"));

TEST(ProcessPointCloud, DefaultConfigKeepsTheBoxAndDropsTheTable) {
  const AnalyticScene scene = TestScene();
  const AnalyticBox box = TestBox();
  const PointCloudConfig config;  // world, crop above the table, 5 mm voxels, 1024 points
  PointCloudWorkspace ws;
  const PointCloudResult r =
      ProcessPointCloud({ObliqueView(scene)}, Eigen::Isometry3d::Identity(), config, &ws);
  ASSERT_FALSE(r.empty);
  ASSERT_EQ(r.points.rows(), 3);
  ASSERT_EQ(r.points.cols(), 1024);
  EXPECT_LT(r.num_cropped, r.num_raw);
  EXPECT_LT(r.num_voxels, r.num_cropped);
  for (int j = 0; j < r.points.cols(); ++j) {
    const Eigen::Vector3d p_O = box.X_WO.inverse() * Col(r.points, j);
    // Voxel centroids of points on a face stay on it; at an edge they move inside by < one voxel.
    EXPECT_TRUE((p_O.cwiseAbs() - box.half_extents_m).maxCoeff() < 1e-5) << j;
    EXPECT_LT(DistanceToSurface(p_O, box.half_extents_m), config.voxel_size_m) << j;
  }
}

// --- Farthest-point sampling -------------------------------------------------------------------------

TEST(FarthestPointSample, ExactlyNDistinctPointsFromALargerCloud) {
  const Eigen::Matrix3Xf p = RandomPoints(3000, 1);
  const std::vector<int> idx = FarthestPointSample(p, 500);
  ASSERT_EQ(idx.size(), 500u);
  EXPECT_EQ(std::set<int>(idx.begin(), idx.end()).size(), 500u);
  for (int i : idx) {
    EXPECT_GE(i, 0);
    EXPECT_LT(i, 3000);
  }
}

TEST(FarthestPointSample, PadsAFewerPointCloudByRepeatingTheFpsOrder) {
  const Eigen::Matrix3Xf p = RandomPoints(100, 2);
  const std::vector<int> idx = FarthestPointSample(p, 256);
  ASSERT_EQ(idx.size(), 256u);
  const std::vector<int> all = FarthestPointSample(p, 100);
  EXPECT_EQ(std::set<int>(all.begin(), all.end()).size(), 100u);
  for (int j = 0; j < 256; ++j) EXPECT_EQ(idx[j], all[j % 100]) << j;
  EXPECT_TRUE(FarthestPointSample(Eigen::Matrix3Xf(3, 0), 16).empty());
  EXPECT_TRUE(FarthestPointSample(p, 0).empty());
}

TEST(FarthestPointSample, DeterministicAndIndependentOfWorkspaceHistory) {
  const Eigen::Matrix3Xf big = RandomPoints(2000, 3), small = RandomPoints(700, 4);
  const std::vector<int> fresh = FarthestPointSample(small, 300);
  FpsWorkspace ws;
  std::vector<int> idx;
  FarthestPointSample(big, 400, &ws, &idx);  // leaves larger buffers behind
  FarthestPointSample(small, 300, &ws, &idx);
  EXPECT_EQ(idx, fresh);
  EXPECT_EQ(FarthestPointSample(small, 300), fresh);
}

TEST(FarthestPointSample, StartsFarthestFromTheCentroidAndFollowsTheReference) {
  const Eigen::Matrix3Xf p = RandomPoints(1500, 5);
  const Eigen::Vector3d c = p.cast<double>().rowwise().mean();
  int farthest = 0;
  for (int i = 1; i < p.cols(); ++i) {
    if ((p.col(i).cast<double>() - c).norm() > (p.col(farthest).cast<double>() - c).norm()) farthest = i;
  }
  const std::vector<int> idx = FarthestPointSample(p, 300);
  EXPECT_EQ(idx[0], farthest);
  EXPECT_EQ(idx, ReferenceFps(p, 300, farthest));
  EXPECT_EQ(FarthestPointSample(p, 300, 42), ReferenceFps(p, 300, 42));
}

TEST(FarthestPointSample, MatchesTheReferenceOnDepthCloudsAndDegenerateShapes) {
  // A depth image: surfaces, dense regions (blocks cut into runs), the camera-facing box.
  const Eigen::Matrix3Xf scene = DepthToPoints(ObliqueView(TestScene()));
  ASSERT_GT(scene.cols(), 10000);
  const std::vector<int> idx = FarthestPointSample(scene, 400);
  EXPECT_EQ(idx, ReferenceFps(scene, 400, idx[0]));
  // Points on a line (two zero extents), and a tight cluster plus one far point.
  Eigen::Matrix3Xf line = Eigen::Matrix3Xf::Zero(3, 500);
  for (int i = 0; i < 500; ++i) line(0, i) = 0.001f * static_cast<float>((i * 7) % 500);
  EXPECT_EQ(FarthestPointSample(line, 100, 3), ReferenceFps(line, 100, 3));
  Eigen::Matrix3Xf cluster = 1e-6f * RandomPoints(300, 12);
  cluster.col(150) << 100.0f, -50.0f, 3.0f;
  const std::vector<int> c = FarthestPointSample(cluster, 50);
  EXPECT_EQ(c[0], 150);
  EXPECT_EQ(c, ReferenceFps(cluster, 50, 150));
  EXPECT_EQ(FarthestPointSample(Eigen::Matrix3Xf::Zero(3, 1), 3), (std::vector<int>{0, 0, 0}));
}

TEST(FarthestPointSample, BreaksTiesByLowestIndex) {
  // An integer grid: squared distances are exact small integers, so ties are everywhere.
  Eigen::Matrix3Xf p(3, 7 * 5 * 3);
  int n = 0;
  for (int i = 0; i < 7; ++i) {
    for (int j = 0; j < 5; ++j) {
      for (int k = 0; k < 3; ++k)
        p.col(n++) << static_cast<float>(i), static_cast<float>(j), static_cast<float>(k);
    }
  }
  const std::vector<int> idx = FarthestPointSample(p, 60, 0);
  EXPECT_EQ(idx, ReferenceFps(p, 60, 0));
  EXPECT_EQ(idx[1], 7 * 5 * 3 - 1);  // the opposite corner (6, 4, 2)
  // Farthest from the centroid (3, 2, 1): all 8 corners tie; the lowest index is (0, 0, 0).
  EXPECT_EQ(FarthestPointSample(p, 1)[0], 0);
}

TEST(FarthestPointSample, CoincidentPointsAreStillChosenOnce) {
  const Eigen::Matrix3Xf p = Eigen::Matrix3Xf::Ones(3, 50);
  const std::vector<int> idx = FarthestPointSample(p, 20);
  EXPECT_EQ(std::set<int>(idx.begin(), idx.end()).size(), 20u);
}

TEST(FarthestPointSample, SpreadsBetterThanRandomSubsets) {
  const Eigen::Matrix3Xf p = RandomPoints(2000, 6);
  const double fps = MinPairwiseDistance(p, FarthestPointSample(p, 128));
  Rng rng(7);
  for (int trial = 0; trial < 5; ++trial) {
    std::vector<int> all(2000);
    for (int i = 0; i < 2000; ++i) all[i] = i;
    for (int i = 0; i < 128; ++i) std::swap(all[i], all[i + rng.UniformInt(2000 - i)]);
    const std::vector<int> random(all.begin(), all.begin() + 128);
    EXPECT_GT(fps, 2.0 * MinPairwiseDistance(p, random)) << trial;
  }
}

TEST(FarthestPointSample, MatchesPclFromTheSameStart) {
  const Eigen::Matrix3Xf p = RandomPoints(1200, 8);
  const std::vector<int> pcl = PclFarthestPointSample(p, 200, 11);
  ASSERT_EQ(pcl.size(), 200u);
  EXPECT_EQ(FarthestPointSample(p, 200, pcl[0]), pcl);
  EXPECT_THROW(PclFarthestPointSample(p, 1200, 11), std::invalid_argument);
}

TEST(FarthestPointSample, RejectsBadArguments) {
  const Eigen::Matrix3Xf p = RandomPoints(10, 9);
  try {
    FarthestPointSample(p, -1);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("num_samples = -1, expected >= 0"));
  }
  EXPECT_THROW(FarthestPointSample(p, 4, 10), std::invalid_argument);
  Eigen::Matrix3Xf bad = p;
  bad(1, 3) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(FarthestPointSample(bad, 4), std::invalid_argument);
}

// --- Crop, voxel grid, colour, fusion ----------------------------------------------------------------

TEST(ProcessPointCloud, CropKeepsExactlyThePointsInsideTheBox) {
  const CameraImage view = ObliqueView(TestScene());
  PointCloudConfig config = KeepAllConfig();
  config.crop = true;
  config.crop_min_m = {-0.1, -0.1, -0.01};
  config.crop_max_m = {0.08, 0.12, 0.06};
  PointCloudWorkspace ws;
  const PointCloudResult r = ProcessPointCloud({view}, Eigen::Isometry3d::Identity(), config, &ws);
  const Eigen::Matrix3Xf all = DepthToPoints(view, config.max_depth_m);
  std::vector<int> inside;
  for (int i = 0; i < all.cols(); ++i) {
    bool in = true;
    for (int a = 0; a < 3; ++a) {
      in = in && all(a, i) >= static_cast<float>(config.crop_min_m[a]) &&
           all(a, i) <= static_cast<float>(config.crop_max_m[a]);
    }
    if (in) inside.push_back(i);
  }
  EXPECT_EQ(r.num_raw, all.cols());
  ASSERT_EQ(r.num_cropped, static_cast<int>(inside.size()));
  ASSERT_EQ(r.points.cols(), static_cast<int>(inside.size()));
  EXPECT_GT(inside.size(), 1000u);
  EXPECT_LT(static_cast<int>(inside.size()), all.cols() / 2);
  for (std::size_t j = 0; j < inside.size(); ++j) {
    EXPECT_EQ(r.points.col(static_cast<int>(j)), all.col(inside[j])) << j;
  }
  // Crop off keeps everything.
  config.crop = false;
  EXPECT_EQ(ProcessPointCloud({view}, Eigen::Isometry3d::Identity(), config, &ws).points.cols(), all.cols());
}

TEST(ProcessPointCloud, VoxelGridEmitsOneCentroidPerOccupiedVoxel) {
  const CameraImage view = ObliqueView(TestScene());
  PointCloudConfig config = KeepAllConfig();
  config.voxel_size_m = 0.02;
  PointCloudWorkspace ws;
  const PointCloudResult r = ProcessPointCloud({view}, Eigen::Isometry3d::Identity(), config, &ws);
  // Group the input points by voxel (the grid is aligned with the frame: floor(p / voxel_size_m)).
  const Eigen::Matrix3Xf input = DepthToPoints(view, config.max_depth_m);
  const float inverse_leaf = 1.0f / static_cast<float>(config.voxel_size_m);
  const auto key = [&](const Eigen::Vector3f& p) {
    return std::make_tuple(static_cast<int>(std::floor(p.x() * inverse_leaf)),
                           static_cast<int>(std::floor(p.y() * inverse_leaf)),
                           static_cast<int>(std::floor(p.z() * inverse_leaf)));
  };
  std::map<std::tuple<int, int, int>, std::pair<Eigen::Vector3d, int>> voxels;
  for (int i = 0; i < input.cols(); ++i) {
    auto& [sum, count] = voxels.try_emplace(key(input.col(i)), Eigen::Vector3d::Zero(), 0).first->second;
    sum += input.col(i).cast<double>();
    ++count;
  }
  EXPECT_EQ(r.num_cropped, input.cols());
  ASSERT_EQ(r.num_voxels, static_cast<int>(voxels.size()));
  ASSERT_EQ(r.points.cols(), r.num_voxels);
  EXPECT_LT(r.num_voxels, input.cols() / 2);
  // One output per occupied voxel, at its centroid: match each output to the voxel with the nearest
  // centroid (keys of the outputs themselves are not used: the box top, z = 0.08 m, lies on a voxel face,
  // where a float centroid can round onto the face).
  std::vector<Eigen::Vector3d> centroids;
  for (const auto& [k, sum_count] : voxels) centroids.push_back(sum_count.first / sum_count.second);
  std::vector<bool> used(centroids.size(), false);
  for (int j = 0; j < r.points.cols(); ++j) {
    const Eigen::Vector3d p = Col(r.points, j);
    std::size_t nearest = 0;
    for (std::size_t v = 1; v < centroids.size(); ++v) {
      if ((centroids[v] - p).squaredNorm() < (centroids[nearest] - p).squaredNorm()) nearest = v;
    }
    EXPECT_LT((centroids[nearest] - p).norm(), 1e-5) << j;
    EXPECT_FALSE(used[nearest]) << "two outputs for one voxel at point " << j;
    used[nearest] = true;
  }
  // voxel_size_m = 0 keeps every point.
  config.voxel_size_m = 0.0;
  const PointCloudResult all = ProcessPointCloud({view}, Eigen::Isometry3d::Identity(), config, &ws);
  EXPECT_EQ(all.num_voxels, input.cols());
  EXPECT_EQ(all.points.cols(), input.cols());
}

TEST(ProcessPointCloud, ColourRowsArePixelColours) {
  const AnalyticScene scene = TestScene();
  const CameraImage view = ObliqueView(scene);
  PointCloudConfig config = KeepAllConfig();
  config.color = true;
  PointCloudWorkspace ws;
  const PointCloudResult r = ProcessPointCloud({view}, Eigen::Isometry3d::Identity(), config, &ws);
  std::vector<int> pixels;
  const Eigen::Matrix3Xf xyz = DepthToPoints(view, config.max_depth_m, &pixels);
  ASSERT_EQ(r.points.rows(), 6);
  ASSERT_EQ(r.points.cols(), xyz.cols());
  int red = 0;
  for (int j = 0; j < r.points.cols(); ++j) {
    EXPECT_EQ(Eigen::Vector3f(r.points.col(j).head<3>()), xyz.col(j));
    for (int c = 0; c < 3; ++c) EXPECT_EQ(r.points(3 + c, j), view.rgb[3 * pixels[j] + c] / 255.0f);
    if (view.segmentation[pixels[j]] == TestBox().id) {
      EXPECT_EQ(r.points(3, j), 200 / 255.0f);
      EXPECT_EQ(r.points(4, j), 40 / 255.0f);
      EXPECT_EQ(r.points(5, j), 30 / 255.0f);
      ++red;
    } else {
      EXPECT_EQ(r.points(3, j), 128 / 255.0f);
    }
  }
  EXPECT_GT(red, 500);
  // With the default pipeline the box keeps its colour (its voxels hold box points only).
  PointCloudConfig defaults;
  defaults.color = true;
  const PointCloudResult d = ProcessPointCloud({view}, Eigen::Isometry3d::Identity(), defaults, &ws);
  ASSERT_EQ(d.points.rows(), 6);
  ASSERT_EQ(d.points.cols(), 1024);
  for (int j = 0; j < d.points.cols(); ++j) EXPECT_EQ(d.points(3, j), 200 / 255.0f) << j;
}

TEST(ProcessPointCloud, FusesCamerasInSelectionOrder) {
  const AnalyticScene scene = TestScene();
  const AnalyticBox box = TestBox();
  const CameraImage left =
      RenderAnalyticScene(scene, "left", kIntrinsics, LookAt({0.5, 0.1, 0.5}, {0, 0, 0}));
  const CameraImage right =
      RenderAnalyticScene(scene, "right", kIntrinsics, LookAt({-0.5, -0.1, 0.5}, {0, 0, 0}));
  const std::vector<CameraImage> views = {left, right};
  const Eigen::Matrix3Xf p_left = DepthToPoints(left, 2.0), p_right = DepthToPoints(right, 2.0);
  PointCloudConfig config = KeepAllConfig();
  PointCloudWorkspace ws;
  const PointCloudResult both = ProcessPointCloud(views, Eigen::Isometry3d::Identity(), config, &ws);
  ASSERT_EQ(both.points.cols(), p_left.cols() + p_right.cols());
  EXPECT_EQ(both.num_raw, both.points.cols());
  EXPECT_EQ(Eigen::Matrix3Xf(both.points.leftCols(p_left.cols())), p_left);
  EXPECT_EQ(Eigen::Matrix3Xf(both.points.rightCols(p_right.cols())), p_right);
  // Both opposite side faces of the box are present (each camera sees one of them).
  int plus_x = 0, minus_x = 0;
  for (int j = 0; j < both.points.cols(); ++j) {
    const Eigen::Vector3d p_O = box.X_WO.inverse() * Col(both.points, j);
    if (std::abs(p_O.z()) < box.half_extents_m.z() - 1e-3) {
      plus_x += std::abs(p_O.x() - box.half_extents_m.x()) < 1e-5;
      minus_x += std::abs(p_O.x() + box.half_extents_m.x()) < 1e-5;
    }
  }
  EXPECT_GT(plus_x, 20);
  EXPECT_GT(minus_x, 20);
  // Selection by name, in the listed order.
  config.cameras = {"right", "left"};
  const PointCloudResult swapped = ProcessPointCloud(views, Eigen::Isometry3d::Identity(), config, &ws);
  EXPECT_EQ(Eigen::Matrix3Xf(swapped.points.leftCols(p_right.cols())), p_right);
  config.cameras = {"right"};
  EXPECT_EQ(ProcessPointCloud(views, Eigen::Isometry3d::Identity(), config, &ws).points.cols(),
            p_right.cols());
  config.cameras = {"wrist"};
  try {
    ProcessPointCloud(views, Eigen::Isometry3d::Identity(), config, &ws);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("camera 'wrist' is not in the observation (views: 'left', 'right')"));
  }
}

TEST(ProcessPointCloud, EmptyCloudIsAStatusNotAnError) {
  AnalyticScene nothing;
  nothing.table = false;
  const CameraImage view = ObliqueView(nothing);
  PointCloudConfig config;
  PointCloudWorkspace ws;
  PointCloudResult r = ProcessPointCloud({view}, Eigen::Isometry3d::Identity(), config, &ws);
  EXPECT_TRUE(r.empty);
  EXPECT_EQ(r.num_raw, 0);
  EXPECT_EQ(r.points.rows(), 3);
  EXPECT_EQ(r.points.cols(), 1024);
  EXPECT_TRUE(r.points.isZero());
  // The table alone is cropped away by the default box (which starts 5 mm above it).
  r = ProcessPointCloud({ObliqueView(AnalyticScene{})}, Eigen::Isometry3d::Identity(), config, &ws);
  EXPECT_TRUE(r.empty);
  EXPECT_GT(r.num_raw, 10000);
  EXPECT_EQ(r.num_cropped, 0);
  // No views at all.
  config.color = true;
  r = ProcessPointCloud({}, Eigen::Isometry3d::Identity(), config, &ws);
  EXPECT_TRUE(r.empty);
  EXPECT_EQ(r.points.rows(), 6);
}

TEST(ProcessPointCloud, WorkspaceReuseGivesIdenticalResults) {
  const CameraImage view = ObliqueView(TestScene());
  PointCloudConfig gray, colour;
  colour.color = true;
  PointCloudWorkspace ws;
  PointCloudResult first, again;
  ProcessPointCloud({view}, Eigen::Isometry3d::Identity(), gray, &ws, &first);
  ProcessPointCloud({view}, Eigen::Isometry3d::Identity(), colour, &ws, &again);
  EXPECT_EQ(Eigen::MatrixXf(again.points.topRows(3)), first.points);
  ProcessPointCloud({view}, Eigen::Isometry3d::Identity(), gray, &ws, &again);
  EXPECT_EQ(again.points, first.points);
  EXPECT_EQ(again.num_voxels, first.num_voxels);
  PointCloudWorkspace other;
  EXPECT_EQ(ProcessPointCloud({view}, Eigen::Isometry3d::Identity(), gray, &other).points, first.points);
}

TEST(ProcessPointCloud, RejectsMismatchedImagesAndInvalidConfigs) {
  CameraImage view = ObliqueView(TestScene());
  PointCloudConfig config;
  config.color = true;
  PointCloudWorkspace ws;
  view.rgb.resize(10);
  try {
    ProcessPointCloud({view}, Eigen::Isometry3d::Identity(), config, &ws);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(),
                HasSubstr("camera 'oblique': rgb has 10 values, expected width * height * 3 = 49152"));
  }
  config.color = false;
  config.num_points = -4;
  try {
    ProcessPointCloud({view}, Eigen::Isometry3d::Identity(), config, &ws);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("invalid PointCloudConfig: num_points = -4: expected >= 0"));
  }
}

// --- Configuration -----------------------------------------------------------------------------------

std::string ConfigErrorOf(const std::string& yaml) {
  try {
    LoadYamlString<PointCloudConfig>(yaml, "pc.yaml", "point_cloud");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(PointCloudConfig, LoadsAndRoundTrips) {
  const PointCloudConfig c = LoadYamlString<PointCloudConfig>(
      "frame: gripper\ncameras: [wrist, front]\ncrop_min_m: [-0.1, -0.1, 0.1]\ncrop_max_m: [0.1, 0.1, 0.3]\n"
      "voxel_size_m: 0.01\nnum_points: 512\ncolor: true\nmax_depth_m: 1.0\n",
      "pc.yaml", "point_cloud");
  EXPECT_EQ(c.frame, "gripper");
  EXPECT_EQ(c.cameras, (std::vector<std::string>{"wrist", "front"}));
  EXPECT_EQ(c.crop_max_m[2], 0.3);
  EXPECT_EQ(c.num_points, 512);
  EXPECT_EQ(c.num_rows(), 6);
  const PointCloudConfig back = LoadYamlString<PointCloudConfig>(ToYaml(c), "resolved.yaml", "point_cloud");
  EXPECT_EQ(ToYaml(back), ToYaml(c));
  EXPECT_EQ(PointCloudConfig().Validate(), "");
}

TEST(PointCloudConfig, ErrorsNameTheProblem) {
  EXPECT_THAT(
      ConfigErrorOf("voxel_size: 0.01\n"),
      HasSubstr("pc.yaml:1:1: unknown key 'voxel_size' in point_cloud (valid: frame, cameras, crop,"));
  const std::string crop = ConfigErrorOf("crop_min_m: [0, 0, 0.5]\ncrop_max_m: [1, 1, 0.1]\n");
  EXPECT_THAT(crop, StartsWith("pc.yaml:"));
  EXPECT_THAT(crop, HasSubstr("crop_min_m[2] = 0.5 must be < crop_max_m[2] = 0.1"));
  EXPECT_THAT(ConfigErrorOf("crop_min_m: [0.2, 0, 0]\ncrop_max_m: [0.2, 1, 1]\n"),
              HasSubstr("crop_min_m[0] = 0.2 must be < crop_max_m[0] = 0.2"));
  EXPECT_THAT(
      ConfigErrorOf("num_points: -1\n"),
      HasSubstr("pc.yaml:1:1: 'num_points' in point_cloud = -1.0 is out of range: expected 0.0 <= num_points <= 65536.0"));
  EXPECT_THAT(
      ConfigErrorOf("frame: camera\n"),
      HasSubstr("'frame' in point_cloud = 'camera': expected frame to be one of: world, base, gripper"));
  EXPECT_THAT(ConfigErrorOf("voxel_size_m: -0.01\n"), HasSubstr("expected 0.0 <= voxel_size_m <= 10.0"));
  EXPECT_THAT(ConfigErrorOf("max_depth_m: 0\n"), HasSubstr("expected 1e-04 <= max_depth_m <= 1000.0"));
  EXPECT_THAT(ConfigErrorOf("cameras: [front, front]\n"), HasSubstr("cameras[1] = 'front' is listed twice"));
  EXPECT_THAT(ConfigErrorOf("voxel_size_m: 0.00001\n"),
              HasSubstr("voxel_size_m = 1e-05 is too small for the crop box"));
  EXPECT_EQ(ConfigErrorOf("voxel_size_m: 0.00001\ncrop: false\n"), "");
}

// --- PCD files ---------------------------------------------------------------------------------------

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("difftop_point_cloud_test_" + name)).string();
}

TEST(Pcd, RoundTripsXyzAndColour) {
  Eigen::MatrixXf xyz = RandomPoints(257, 10);
  const std::string a = TempPath("xyz.pcd");
  SavePcd(a, xyz);
  EXPECT_EQ(LoadPcd(a), xyz);
  Eigen::MatrixXf rgb(6, 100);
  rgb.topRows(3) = RandomPoints(100, 11);
  for (int j = 0; j < 100; ++j) {
    for (int c = 0; c < 3; ++c) rgb(3 + c, j) = static_cast<float>((37 * j + 91 * c) % 256) / 255.0f;
  }
  const std::string b = TempPath("rgb.pcd");
  SavePcd(b, rgb);
  EXPECT_EQ(LoadPcd(b), rgb);
  std::filesystem::remove(a);
  std::filesystem::remove(b);
}

TEST(Pcd, ErrorsNameTheFile) {
  const std::string missing = TempPath("missing.pcd");
  try {
    LoadPcd(missing);
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_THAT(e.what(), StartsWith(missing + ": PCD file not found"));
  }
  try {
    SavePcd("/nonexistent_dir_difftop/x.pcd", Eigen::MatrixXf::Zero(3, 4));
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_THAT(e.what(), StartsWith("/nonexistent_dir_difftop/x.pcd: cannot write PCD file"));
  }
  EXPECT_THROW(SavePcd(TempPath("bad.pcd"), Eigen::MatrixXf::Zero(4, 4)), std::invalid_argument);
}

}  // namespace
}  // namespace difftop
