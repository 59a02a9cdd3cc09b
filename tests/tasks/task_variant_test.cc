// A task variant made only of a YAML file (tasks/configs/lift_cube_large.yaml: class lift_cube with a
// larger cube, another camera and other randomization ranges) loads by path with the values it sets and
// the class's defaults for the rest, renders the cube where the variant puts it, and its expert succeeds.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "core/paths.h"
#include "envs/env.h"
#include "tasks/demos.h"
#include "tasks/lift_cube.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

std::string VariantPath() { return RepoRoot() + "/tasks/configs/lift_cube_large.yaml"; }

TEST(TaskVariant, LoadsByPathWithItsOwnValuesAndTheClassDefaults) {
  const TaskConfig c = LoadTaskConfig(VariantPath());
  const TaskConfig base = LoadTaskConfig("lift_cube");
  EXPECT_EQ(c.name, "lift_cube_large");
  EXPECT_EQ(c.task_class, "lift_cube");
  EXPECT_EQ(c.source_file, VariantPath());
  // What the variant sets.
  ASSERT_NE(c.FindObject("cube"), nullptr);
  EXPECT_EQ(c.FindObject("cube")->geometry.size_m, (std::array<double, 3>{0.06, 0.06, 0.06}));
  EXPECT_EQ(c.FindObject("cube")->mass_kg, 0.15);
  EXPECT_EQ(c.randomization.at("cube_xy_m").low, (std::vector<double>{0.08, -0.2}));
  EXPECT_EQ(c.randomization.at("cube_xy_m").high, (std::vector<double>{0.18, -0.1}));
  EXPECT_EQ(c.randomization.at("cube_yaw_rad").low, std::vector<double>{-0.5});
  EXPECT_EQ(c.success.at("lift_height_m"), 0.08);
  ASSERT_EQ(c.cameras.size(), 1u);
  EXPECT_EQ(c.cameras[0].name, "side");
  EXPECT_EQ(c.cameras[0].width, 96);
  EXPECT_EQ(c.cameras[0].height, 72);
  EXPECT_EQ(c.cameras[0].position_m, (std::array<double, 3>{0.15, -0.6, 0.4}));
  EXPECT_EQ(c.pointcloud.num_points, 256);
  EXPECT_EQ(c.eval.seed_start, 200000);
  // What it leaves out comes from the schema and the class, exactly as for the shipped config.
  EXPECT_EQ(c.metrics, base.metrics);
  EXPECT_EQ(c.observations, base.observations);
  EXPECT_EQ(c.substeps(), base.substeps());
  EXPECT_EQ(c.robot.max_delta_pos_m, base.robot.max_delta_pos_m);
  EXPECT_EQ(c.pointcloud.voxel_size_m, base.pointcloud.voxel_size_m);
  EXPECT_EQ(c.cameras[0].up, base.cameras[0].up);
  EXPECT_NE(c.robot.home_position_m, base.robot.home_position_m);
  // The resolved variant is itself a config that resolves to the same thing.
  const std::string resolved = ToYaml(c);
  EXPECT_EQ(ToYaml(LoadTaskConfigFromString(resolved, "resolved.yaml")), resolved);
  // And the class is the one the registry builds for it.
  EXPECT_NE(dynamic_cast<LiftCube*>(MakeTask(c).get()), nullptr);
}

// Pixels of object `name` in the camera's segmentation image, and their centroid (u, v) in continuous
// pixel coordinates.
struct Blob {
  int pixels = 0;
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
};
Blob FindObject(const Env& env, const CameraImage& view, const std::string& name) {
  const std::vector<std::string> names = env.segmentation_names();
  const int id = static_cast<int>(std::find(names.begin(), names.end(), name) - names.begin());
  Blob b;
  for (int v = 0; v < view.intrinsics.height; ++v) {
    for (int u = 0; u < view.intrinsics.width; ++u) {
      if (view.segmentation[v * view.intrinsics.width + u] != id) continue;
      ++b.pixels;
      b.centroid += Eigen::Vector2d(u + 0.5, v + 0.5);
    }
  }
  if (b.pixels > 0) b.centroid /= b.pixels;
  return b;
}

Eigen::Vector2d Project(const CameraImage& view, const Eigen::Vector3d& p_W) {
  const Eigen::Vector3d p_C = view.X_WC.inverse() * p_W;
  const Intrinsics& k = view.intrinsics;
  return {k.fx * p_C.x() / p_C.z() + k.cx, k.fy * p_C.y() / p_C.z() + k.cy};
}

TEST(TaskVariant, RendersTheCubeWhereTheVariantPutsIt) {
  const TaskConfig config = LoadTaskConfig(VariantPath());
  // The same scene with the shipped 4 cm cube, for the size comparison.
  TaskConfig small = config;
  for (ObjectConfig& o : small.objects) {
    if (o.name == "cube") o.geometry.size_m = {0.04, 0.04, 0.04};
  }
  Env env(MakeTask(config), EnvOptions{});
  Env env_small(MakeTask(small), EnvOptions{});
  for (uint64_t seed : {0, 1, 2}) {
    env.Reset(seed);
    env_small.Reset(seed);
    const Eigen::Vector3d p_WCube = env.scene().X_WO("cube").translation();
    // The cube lies in the variant's region (the shipped region is [-0.1, 0.1]^2), on the table.
    EXPECT_GE(p_WCube.x(), 0.08 - 1e-3);
    EXPECT_LE(p_WCube.x(), 0.18 + 1e-3);
    EXPECT_GE(p_WCube.y(), -0.2 - 1e-3);
    EXPECT_LE(p_WCube.y(), -0.1 + 1e-3);
    EXPECT_NEAR(p_WCube.z(), 0.03, 2e-3);
    const std::vector<CameraImage> views = env.RenderAll();
    ASSERT_EQ(views.size(), 1u);
    const CameraImage& side = views[0];
    EXPECT_EQ(side.name, "side");
    ASSERT_EQ(side.segmentation.size(), 96u * 72u);
    // The camera sits where the variant says.
    EXPECT_LT((side.X_WC.translation() - Eigen::Vector3d(0.15, -0.6, 0.4)).norm(), 1e-9);
    const Blob cube = FindObject(env, side, "cube");
    ASSERT_GT(cube.pixels, 20) << "seed " << seed;
    // Its pixels are centred near the projection of its centre (the centroid of a cube's visible faces
    // is a few pixels off the centre's projection).
    EXPECT_LT((cube.centroid - Project(side, p_WCube)).norm(), 3.0) << "seed " << seed;
    // A 6 cm cube covers about (6/4)^2 = 2.25 times the pixels of a 4 cm cube at the same place.
    const Blob small_cube = FindObject(env_small, env_small.RenderAll()[0], "cube");
    ASSERT_GT(small_cube.pixels, 0);
    const double ratio = static_cast<double>(cube.pixels) / small_cube.pixels;
    EXPECT_GT(ratio, 1.8) << "seed " << seed;
    EXPECT_LT(ratio, 2.8) << "seed " << seed;
  }
}

TEST(TaskVariant, ExpertSucceedsOnSeveralSeeds) {
  const TaskConfig config = LoadTaskConfig(VariantPath());
  EnvOptions options;
  options.stop_after_success_steps = 3;
  Env env(MakeTask(config), options);
  const auto& task = static_cast<const LiftCube&>(env.task());
  for (uint64_t seed = 0; seed < 6; ++seed) {
    const DemoEpisode e = RunExpertEpisode(&env, config.demos.seed_start + seed, {"state"});
    EXPECT_TRUE(e.success) << "seed " << seed;
    // Lifted by the variant's 8 cm, from the 6 cm cube's resting height.
    EXPECT_NEAR(task.initial_height(), 0.03, 1e-12);
    EXPECT_GE(env.scene().X_WO("cube").translation().z(), 0.03 + 0.08) << "seed " << seed;
  }
}

}  // namespace
}  // namespace difftop
