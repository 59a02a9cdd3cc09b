// Point-cloud processing (perception/point_cloud.h): one synthetic tabletop depth image to the policy's
// 1024 points, and our farthest-point sampling against PCL's.
//   ./build/difftop_bench --benchmark_filter=pointcloud/
// Counters: raw (valid depth pixels), cropped, voxels (points entering FPS), per iteration.

#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "core/rng.h"
#include "perception/analytic_scene.h"
#include "perception/farthest_point_sampling.h"
#include "perception/point_cloud.h"

namespace difftop {
namespace {

// A table that fills the view and three boxes near the origin, seen by a camera 0.9 m away at 45 degrees.
CameraImage TabletopView(int size) {
  AnalyticScene scene;
  scene.table_half_size_m = 1.5;
  const double yaws[3] = {0.3, -0.7, 1.2};
  const Eigen::Vector3d centres[3] = {{0.05, 0.1, 0.04}, {-0.15, -0.05, 0.03}, {0.15, -0.12, 0.06}};
  const Eigen::Vector3d halves[3] = {{0.04, 0.04, 0.04}, {0.06, 0.03, 0.03}, {0.03, 0.05, 0.06}};
  for (int i = 0; i < 3; ++i) {
    AnalyticBox box;
    box.X_WO.linear() = Eigen::AngleAxisd(yaws[i], Eigen::Vector3d::UnitZ()).toRotationMatrix();
    box.X_WO.translation() = centres[i];
    box.half_extents_m = halves[i];
    box.id = i + 1;
    scene.boxes.push_back(box);
  }
  return RenderAnalyticScene(scene, "front", Intrinsics::FromFov(size, size, 60.0),
                             LookAt({0.0, -0.65, 0.65}, {0.0, 0.0, 0.0}));
}

// The workspace box including the table top (the worst case for the number of points).
PointCloudConfig WithTable() {
  PointCloudConfig config;
  config.crop_min_m = {-0.6, -0.6, -0.01};
  config.crop_max_m = {0.6, 0.6, 0.6};
  return config;
}

void RunProcess(benchmark::State& state, int size, const PointCloudConfig& config) {
  const std::vector<CameraImage> views = {TabletopView(size)};
  PointCloudWorkspace ws;
  PointCloudResult result;
  for (auto _ : state) {
    ProcessPointCloud(views, Eigen::Isometry3d::Identity(), config, &ws, &result);
    benchmark::DoNotOptimize(result.points.data());
  }
  state.counters["raw"] = result.num_raw;
  state.counters["cropped"] = result.num_cropped;
  state.counters["voxels"] = result.num_voxels;
}

void BM_Process84To1024(benchmark::State& state) { RunProcess(state, 84, WithTable()); }
void BM_Process84To1024TableCropped(benchmark::State& state) { RunProcess(state, 84, PointCloudConfig()); }
void BM_Process84To1024Colour(benchmark::State& state) {
  PointCloudConfig config = WithTable();
  config.color = true;
  RunProcess(state, 84, config);
}
void BM_Process128To1024(benchmark::State& state) { RunProcess(state, 128, WithTable()); }
// Stages: back-projection + crop alone, then + voxel grid (no FPS); FPS is the rest.
void BM_Backproject84(benchmark::State& state) {
  PointCloudConfig config = WithTable();
  config.voxel_size_m = 0.0;
  config.num_points = 0;
  RunProcess(state, 84, config);
}
void BM_VoxelGrid84(benchmark::State& state) {
  PointCloudConfig config = WithTable();
  config.num_points = 0;
  RunProcess(state, 84, config);
}

Eigen::Matrix3Xf RandomTabletop(int n) {
  Rng rng(3);
  Eigen::Matrix3Xf p(3, n);
  for (int i = 0; i < n; ++i)
    p.col(i) << rng.Uniform(-0.4, 0.4), rng.Uniform(-0.4, 0.4), rng.Uniform(0.0, 0.1);
  return p;
}

void BM_FpsOurs(benchmark::State& state) {
  const Eigen::Matrix3Xf p = RandomTabletop(static_cast<int>(state.range(0)));
  FpsWorkspace ws;
  std::vector<int> idx;
  for (auto _ : state) {
    FarthestPointSample(p, 1024, &ws, &idx);
    benchmark::DoNotOptimize(idx.data());
  }
}

void BM_FpsPcl(benchmark::State& state) {
  const Eigen::Matrix3Xf p = RandomTabletop(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    std::vector<int> idx = PclFarthestPointSample(p, 1024, 1);
    benchmark::DoNotOptimize(idx.data());
  }
}

BENCHMARK(BM_Process84To1024)->Name("pointcloud/process_84x84_to_1024")->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Process84To1024TableCropped)
    ->Name("pointcloud/process_84x84_to_1024_table_cropped")
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Process84To1024Colour)
    ->Name("pointcloud/process_84x84_to_1024_color")
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Process128To1024)->Name("pointcloud/process_128x128_to_1024")->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Backproject84)->Name("pointcloud/stage_backproject_crop_84x84")->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_VoxelGrid84)
    ->Name("pointcloud/stage_backproject_crop_voxel_84x84")
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_FpsOurs)
    ->Name("pointcloud/fps_ours_to_1024")
    ->Arg(2000)
    ->Arg(7000)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_FpsPcl)->Name("pointcloud/fps_pcl_to_1024")->Arg(2000)->Arg(7000)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace difftop
