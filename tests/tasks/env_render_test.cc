// The renderer's depth and segmentation of a real Env scene (boxes, a static mesh, the gripper's palm
// and fingers from the Bullet multibody) agree with Bullet ray casts through the same pixels of the
// same world: every pixel's ray from the camera centre through its centre (u + 0.5, v + 0.5).
#include <gtest/gtest.h>

#include <cmath>

#include <BulletCollision/NarrowPhaseCollision/btRaycastCallback.h>

#include "core/paths.h"
#include "envs/env.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

TEST(EnvRender, DepthAndSegmentationAgreeWithBulletRayCasts) {
  const TaskConfig config = LoadTaskConfig(RepoRoot() + "/tests/data/render_scene.yaml");
  EnvOptions options;
  options.keep_depth = true;
  Env env(MakeTask(config), options);
  env.Reset(0);
  const std::vector<CameraImage> views = env.RenderAll();
  ASSERT_EQ(views.size(), 1u);
  const CameraImage& img = views[0];
  const Intrinsics& K = img.intrinsics;
  const btCollisionWorld* world = env.scene().world().dynamics();
  const Eigen::Vector3d origin = img.X_WC.translation();
  int compared = 0, depth_ok = 0, seg_ok = 0, robot_pixels = 0, mesh_pixels = 0;
  const std::vector<std::string> names = env.segmentation_names();
  for (int v = 0; v < K.height; ++v) {
    for (int u = 0; u < K.width; ++u) {
      const Eigen::Vector3d ray_C((u + 0.5 - K.cx) / K.fx, (v + 0.5 - K.cy) / K.fy, 1.0);
      const Eigen::Vector3d dir_W = img.X_WC.linear() * ray_C;
      const Eigen::Vector3d to = origin + 5.0 * dir_W;
      btCollisionWorld::ClosestRayResultCallback hit(btVector3(origin.x(), origin.y(), origin.z()),
                                                     btVector3(to.x(), to.y(), to.z()));
      hit.m_flags |= btTriangleRaycastCallback::kF_UseGjkConvexCastRaytest;  // exact on boxes
      world->rayTest(hit.m_rayFromWorld, hit.m_rayToWorld, hit);
      const int i = v * K.width + u;
      const float depth = img.depth_m[i];
      const int seg = img.segmentation[i];
      ++compared;
      if (!hit.hasHit()) {
        depth_ok += std::isinf(depth) ? 1 : 0;
        seg_ok += seg == -1 ? 1 : 0;
        continue;
      }
      const double z_ray = 5.0 * hit.m_closestHitFraction;  // along the ray with z_C = 1 per unit length
      const double tolerance = 1e-3 + 1e-3 * z_ray;
      depth_ok += std::abs(depth - z_ray) <= tolerance ? 1 : 0;
      const int id = hit.m_collisionObject->getUserIndex2();
      seg_ok += seg == id ? 1 : 0;
      if (id >= 0 && names[id].rfind("gripper", 0) == 0) ++robot_pixels;
      if (id >= 0 && names[id] == "mug") ++mesh_pixels;
    }
  }
  // The scene is what the test is about: the gripper and the mesh are in view.
  EXPECT_GT(robot_pixels, 200);
  EXPECT_GT(mesh_pixels, 100);
  // Silhouette pixels may disagree by one pixel of coverage: 99.5% must agree.
  EXPECT_GE(depth_ok, 0.995 * compared) << depth_ok << " of " << compared;
  EXPECT_GE(seg_ok, 0.995 * compared) << seg_ok << " of " << compared;
}

}  // namespace
}  // namespace difftop
