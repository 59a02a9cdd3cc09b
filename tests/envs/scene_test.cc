// Scene::AddObject honours ObjectConfig::collision: a visual-only object is rendered (it is a visual)
// but nothing collides with it, touches it or hits it with a ray.
#include "envs/scene.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/errors.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;

ObjectConfig Box(const std::string& name, const std::array<double, 3>& size_m,
                 const std::array<double, 3>& p_m, double mass_kg) {
  ObjectConfig o;
  o.name = name;
  o.geometry.shape = "box";
  o.geometry.size_m = size_m;
  o.position_m = p_m;
  o.mass_kg = mass_kg;
  return o;
}

// A table (top at z = 0), a 1 cm thick slab 10 cm above it, and a 4 cm cube dropped onto the slab from
// 20 cm; the gripper waits at its home pose, out of the way. After 1.5 s: where the cube is and what
// touches it.
struct DropResult {
  double cube_z_m;
  bool cube_touches_slab;
  bool cube_touches_table;
  std::string ray_hit;  // name of the first body a vertical ray through the slab hits
  bool slab_is_visual;
};

DropResult Drop(bool slab_collides) {
  TaskConfig config;
  config.name = "scene_test";
  config.robot.home_position_m = {0.3, 0.3, 0.3};
  Scene scene(config);
  scene.AddObject(Box("table", {1.0, 1.0, 0.05}, {0.0, 0.0, -0.025}, 0.0));
  ObjectConfig slab = Box("slab", {0.2, 0.2, 0.01}, {0.0, 0.0, 0.1}, 0.0);
  slab.collision = slab_collides;
  scene.AddObject(slab);
  scene.AddObject(Box("cube", {0.04, 0.04, 0.04}, {0.0, 0.0, 0.2}, 0.1));
  for (int i = 0; i < 360; ++i) scene.world().Step();
  DropResult r;
  r.cube_z_m = scene.X_WO("cube").translation().z();
  r.cube_touches_slab = scene.InContact("cube", "slab");
  r.cube_touches_table = scene.InContact("cube", "table");
  btCollisionWorld::ClosestRayResultCallback ray(btVector3(0.08, 0.0, 0.5), btVector3(0.08, 0.0, -0.5));
  scene.world().dynamics()->rayTest(ray.m_rayFromWorld, ray.m_rayToWorld, ray);
  r.ray_hit = ray.hasHit() ? scene.world().rigid_body_name(ray.m_collisionObject->getUserIndex()) : "";
  r.slab_is_visual = false;
  for (const Visual& v : scene.world().visuals()) r.slab_is_visual = r.slab_is_visual || v.name == "slab";
  return r;
}

TEST(Scene, CollidingSlabCatchesTheCube) {
  const DropResult r = Drop(true);
  EXPECT_NEAR(r.cube_z_m, 0.105 + 0.02, 2e-3);
  EXPECT_TRUE(r.cube_touches_slab);
  EXPECT_FALSE(r.cube_touches_table);
  EXPECT_EQ(r.ray_hit, "slab");
}

TEST(Scene, VisualOnlySlabIsRenderedButNotCollided) {
  const DropResult r = Drop(false);
  EXPECT_NEAR(r.cube_z_m, 0.02, 2e-3);  // fell through the slab onto the table
  EXPECT_FALSE(r.cube_touches_slab);
  EXPECT_TRUE(r.cube_touches_table);
  EXPECT_EQ(r.ray_hit, "table");
  EXPECT_TRUE(r.slab_is_visual);
}

TEST(Scene, VisualOnlyObjectsMustBeStatic) {
  try {
    LoadYamlString<ObjectConfig>("name: ghost\nshape: box\nmass_kg: 0.1\ncollision: false\n", "ghost.yaml",
                                 "object");
    FAIL() << "expected a ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("ghost.yaml:"));
    EXPECT_THAT(e.what(), HasSubstr("collision: false needs a static object (mass_kg: 0)"));
  }
  World world{PhysicsConfig{}};
  BodyProperties props;
  props.mass_kg = 0.1;
  props.collision = false;
  ShapeConfig box;
  EXPECT_THROW(world.AddRigidBody("ghost", box, props, btTransform::getIdentity(), Eigen::Vector4f::Ones()),
               std::invalid_argument);
}

}  // namespace
}  // namespace difftop
