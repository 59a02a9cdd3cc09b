// stack_cube: the success predicate and metrics on hand-placed states, and the reset distribution.
#include "tasks/stack_cube.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "envs/env.h"
#include "tasks/common.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;

// Puts body `name` at pose X_WO, at rest.
void Place(Scene* scene, const std::string& name, const Eigen::Isometry3d& X_WO) {
  btRigidBody* body = scene->body(name);
  body->setWorldTransform(ToBullet(X_WO));
  body->setInterpolationWorldTransform(ToBullet(X_WO));
  body->setLinearVelocity(btVector3(0, 0, 0));
  body->setAngularVelocity(btVector3(0, 0, 0));
}

Eigen::VectorXf Hold(const Env& env, double gripper) {
  const Robot& robot = env.scene().robot();
  return ActionTowards(robot, robot.X_WG().translation(), robot.yaw(), gripper);
}

class StackCubeTest : public ::testing::Test {
 protected:
  StackCubeTest() : env_(MakeTask(LoadTaskConfig("stack_cube")), EnvOptions{}) { env_.Reset(0); }
  const StackCube& task() const { return dynamic_cast<const StackCube&>(env_.task()); }
  // The pose that puts the cube's centre at (dx, dy) from the base's and its bottom `gap` above the
  // base's top, turned by `yaw`.
  Eigen::Isometry3d OnBase(double dx, double dy, double gap, double yaw = 0.3) const {
    const Eigen::Vector3d p_base = env_.scene().X_WO("base").translation();
    return PlanarPose(p_base.x() + dx, p_base.y() + dy,
                      p_base.z() + task().base_half_height() + gap + task().cube_half_height(), yaw);
  }
  Env env_;
};

TEST_F(StackCubeTest, MetricsOfAHandPlacedCube) {
  Place(&env_.scene(), "cube", OnBase(0.006, -0.008, 0.003));
  const std::map<std::string, double> m = task().Metrics(env_.scene());
  EXPECT_NEAR(m.at("xy_offset_m"), 0.01, 1e-12);
  EXPECT_NEAR(m.at("height_error_m"), 0.003, 1e-12);
  EXPECT_TRUE(task().Success(env_.scene()));
  // On the table beside the base: 5 cm below the base's top.
  const Eigen::Vector3d p_base = env_.scene().X_WO("base").translation();
  Place(&env_.scene(), "cube", PlanarPose(p_base.x() + 0.1, p_base.y(), 0.02, 0.0));
  EXPECT_NEAR(task().Metrics(env_.scene()).at("height_error_m"), -0.05, 1e-12);
  EXPECT_NEAR(task().Metrics(env_.scene()).at("xy_offset_m"), 0.1, 1e-12);
  EXPECT_FALSE(task().Success(env_.scene()));
}

TEST_F(StackCubeTest, EachConditionOfSuccessIsNeeded) {
  Place(&env_.scene(), "cube", OnBase(0.0, 0.019, 0.0));
  EXPECT_TRUE(task().Success(env_.scene()));
  Place(&env_.scene(), "cube", OnBase(0.0, 0.021, 0.0));  // centre too far from the base's
  EXPECT_FALSE(task().Success(env_.scene()));
  Place(&env_.scene(), "cube", OnBase(0.0, 0.0, 0.0049));
  EXPECT_TRUE(task().Success(env_.scene()));
  Place(&env_.scene(), "cube", OnBase(0.0, 0.0, 0.0051));  // hovering above it
  EXPECT_FALSE(task().Success(env_.scene()));
  Place(&env_.scene(), "cube", OnBase(0.0, 0.0, -0.0051));  // sunk into it
  EXPECT_FALSE(task().Success(env_.scene()));
  Place(&env_.scene(), "cube", OnBase(0.0, 0.0, 0.0));
  env_.scene().body("cube")->setLinearVelocity(btVector3(0.0, 0.04, 0.0));
  EXPECT_TRUE(task().Success(env_.scene()));
  env_.scene().body("cube")->setLinearVelocity(btVector3(0.0, 0.0, -0.06));  // still falling
  EXPECT_FALSE(task().Success(env_.scene()));
}

TEST_F(StackCubeTest, ACubeSetDownOnTheBaseRestsThereAndSucceeds) {
  Place(&env_.scene(), "cube", OnBase(0.01, 0.0, 0.002));
  StepResult r;
  for (int t = 0; t < 5; ++t) r = env_.Step(Hold(env_, -1.0));
  EXPECT_TRUE(r.info.success);
  EXPECT_NEAR(r.info.metrics.at("xy_offset_m"), 0.01, 1e-3);
  EXPECT_NEAR(r.info.metrics.at("height_error_m"), 0.0, 1e-3);
}

TEST_F(StackCubeTest, AHeldCubeOnTheBaseIsNotASuccess) {
  Place(&env_.scene(), "cube", OnBase(0.0, 0.0, 0.0));
  const Robot& robot = env_.scene().robot();
  const Eigen::Isometry3d X_WC = env_.scene().X_WO("cube");
  const double yaw = NearestSymmetricYaw(YawOf(X_WC), M_PI / 2, robot.yaw());
  StepResult r;
  for (int t = 0; t < 12; ++t)
    r = env_.Step(ActionTowards(robot, X_WC * Eigen::Vector3d(0, 0, 0.06), yaw, -1.0));
  for (int t = 0; t < 6; ++t)
    r = env_.Step(ActionTowards(robot, env_.scene().X_WO("cube").translation(), yaw, -1.0));
  EXPECT_TRUE(r.info.success);  // fingers open around it, not touching
  for (int t = 0; t < 4; ++t) r = env_.Step(Hold(env_, 1.0));
  ASSERT_TRUE(env_.scene().RobotTouches("cube"));
  EXPECT_LT(std::abs(r.info.metrics.at("height_error_m")), 0.005);
  EXPECT_FALSE(r.info.success);
}

TEST_F(StackCubeTest, ResetsKeepTheCubesApartAndOnTheTable) {
  const double min_separation = task().min_separation_m();
  EXPECT_NEAR(min_separation, std::hypot(0.02, 0.02) + std::hypot(0.025, 0.025) + 0.03, 1e-12);
  const TaskConfig& c = env_.config();
  for (uint64_t seed = 0; seed < 40; ++seed) {
    env_.Reset(seed);
    const Eigen::Vector3d p_cube = env_.scene().X_WO("cube").translation();
    const Eigen::Vector3d p_base = env_.scene().X_WO("base").translation();
    EXPECT_GE((p_cube - p_base).head<2>().norm(), min_separation - 1e-4) << "seed " << seed;
    EXPECT_NEAR(p_cube.z(), 0.02, 1e-3);
    EXPECT_NEAR(p_base.z(), 0.025, 1e-3);
    for (int i = 0; i < 2; ++i) {
      EXPECT_GE(p_cube[i], c.randomization.at("cube_xy_m").low[i] - 1e-3);
      EXPECT_LE(p_cube[i], c.randomization.at("cube_xy_m").high[i] + 1e-3);
      EXPECT_GE(p_base[i], c.randomization.at("base_xy_m").low[i] - 1e-3);
      EXPECT_LE(p_base[i], c.randomization.at("base_xy_m").high[i] + 1e-3);
    }
    EXPECT_FALSE(task().Success(env_.scene()));
  }
}

TEST_F(StackCubeTest, PrivilegedStateLayout) {
  const Eigen::VectorXf s = task().PrivilegedState(env_.scene());
  ASSERT_EQ(s.size(), 20);
  const Eigen::Vector3f p_cube = env_.scene().X_WO("cube").translation().cast<float>();
  const Eigen::Vector3f p_base = env_.scene().X_WO("base").translation().cast<float>();
  const Eigen::Vector3f p_tcp = env_.scene().robot().X_WG().translation().cast<float>();
  EXPECT_TRUE(s.segment<3>(0).isApprox(p_cube));
  EXPECT_NEAR(s.segment<4>(3).norm(), 1.0f, 1e-5f);
  EXPECT_GE(s[6], 0.0f);
  EXPECT_TRUE(s.segment<3>(7).isApprox(p_base));
  EXPECT_NEAR(s.segment<4>(10).norm(), 1.0f, 1e-5f);
  EXPECT_TRUE(s.segment<3>(14).isApprox(p_cube - p_tcp, 1e-5f));
  EXPECT_TRUE(s.segment<3>(17).isApprox(p_base - p_cube, 1e-5f));
}

TEST(StackCube, RangesWithoutRoomForBothCubesAreAConfigError) {
  TaskConfig config = LoadTaskConfig("stack_cube");
  config.randomization.at("cube_xy_m").low = {0.0, 0.0};
  config.randomization.at("cube_xy_m").high = {0.02, 0.02};
  config.randomization.at("base_xy_m").low = {0.0, 0.0};
  config.randomization.at("base_xy_m").high = {0.02, 0.02};
  Env env(MakeTask(config), EnvOptions{});
  try {
    env.Reset(0);
    FAIL() << "expected a ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("cube_xy_m and base_xy_m leave no room to place the cubes"));
  }
}

}  // namespace
}  // namespace difftop
