#include "envs/robot.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "envs/world.h"

namespace difftop {
namespace {

// A table (static box, top at z = 0) and a cube on it.
struct Scene {
  explicit Scene(const RobotConfig& rc = {}) : world(PhysicsConfig{}) {
    ShapeConfig table;
    table.size_m = {1.0, 1.0, 0.05};
    world.AddRigidBody("table", table, BodyProperties{}, btTransform(btQuaternion::getIdentity(), btVector3(0, 0, -0.025)),
                       Eigen::Vector4f(0.8f, 0.8f, 0.8f, 1.f));
    ShapeConfig cube;
    cube.size_m = {0.04, 0.04, 0.04};
    BodyProperties props;
    props.mass_kg = 0.1;
    props.friction = 1.0;
    cube_index = world.AddRigidBody("cube", cube, props, btTransform(btQuaternion::getIdentity(), btVector3(0.05, 0.0, 0.02)),
                                    Eigen::Vector4f(1.f, 0.f, 0.f, 1.f));
    robot = std::make_unique<Robot>(rc, &world);
  }
  void ControlStep(const Eigen::VectorXf& a, int substeps = 24) {
    robot->SetAction(a);
    for (int s = 1; s <= substeps; ++s) {
      robot->ApplySubstep(s, substeps);
      world.Step();
    }
  }
  Eigen::Vector3d cube() const { return ToEigen(world.rigid_body(cube_index)->getWorldTransform().getOrigin()); }
  World world;
  int cube_index = -1;
  std::unique_ptr<Robot> robot;
};

Eigen::VectorXf Action(double x, double y, double z, double yaw, double g) {
  Eigen::VectorXf a(5);
  a << x, y, z, yaw, g;
  return a;
}

// A proportional move of the TCP towards p (normalized, clipped).
Eigen::VectorXf Towards(const Scene& s, const Eigen::Vector3d& p, double g) {
  const Eigen::Vector3d d = (p - s.robot->X_WG().translation()) / s.robot->config().max_delta_pos_m;
  return Action(std::clamp(d.x(), -1.0, 1.0), std::clamp(d.y(), -1.0, 1.0), std::clamp(d.z(), -1.0, 1.0), 0.0, g);
}

TEST(Robot, HoldsHomePoseAgainstGravity) {
  Scene s;
  for (int i = 0; i < 10; ++i) s.ControlStep(Action(0, 0, 0, 0, -1));
  const Eigen::Vector3d p = s.robot->X_WG().translation();
  EXPECT_NEAR(p.x(), 0.0, 1e-3);
  EXPECT_NEAR(p.z(), 0.25, 2e-3);
  EXPECT_NEAR(s.robot->finger_opening(), 2 * s.robot->config().finger_travel_m, 2e-3);
}

TEST(Robot, DeltaActionsMoveTheTcpByTheirScale) {
  Scene s;
  for (int i = 0; i < 5; ++i) s.ControlStep(Action(1, 0, 0, 0, -1));
  for (int i = 0; i < 5; ++i) s.ControlStep(Action(0, 0, 0, 0, -1));
  EXPECT_NEAR(s.robot->X_WG().translation().x(), 5 * 0.02, 2e-3);
  for (int i = 0; i < 4; ++i) s.ControlStep(Action(0, 0, 0, 1, -1));
  for (int i = 0; i < 5; ++i) s.ControlStep(Action(0, 0, 0, 0, -1));
  EXPECT_NEAR(s.robot->yaw(), 4 * 0.2, 1e-2);
}

TEST(Robot, WorkspaceClampsTheTarget) {
  Scene s;
  for (int i = 0; i < 40; ++i) s.ControlStep(Action(0, 0, 1, 0, -1));
  EXPECT_LE(s.robot->target_position().z(), 0.4 + 1e-12);
  EXPECT_NEAR(s.robot->X_WG().translation().z(), 0.4, 3e-3);
}

TEST(Robot, GraspsAndLiftsACube) {
  Scene s;
  const Eigen::Vector3d above = s.cube() + Eigen::Vector3d(0, 0, 0.1);
  for (int i = 0; i < 30; ++i) s.ControlStep(Towards(s, above, -1));
  for (int i = 0; i < 20; ++i) s.ControlStep(Towards(s, s.cube(), -1));
  EXPECT_NEAR(s.robot->X_WG().translation().z(), 0.02, 5e-3);
  for (int i = 0; i < 10; ++i) s.ControlStep(Action(0, 0, 0, 0, 1));
  EXPECT_NEAR(s.robot->finger_opening(), 0.04, 2e-3);  // squeezing the 4 cm cube
  for (int i = 0; i < 15; ++i) s.ControlStep(Action(0, 0, 1, 0, 1));
  EXPECT_GT(s.cube().z(), 0.15);
  EXPECT_NEAR(s.cube().z() - s.robot->X_WG().translation().z(), 0.0, 0.01);
}

// The fingers are coupled like a parallel gripper's linkage: a held cube stays centred between them when
// the palm accelerates back and forth along the finger axis (y), and when it closes on an off-centre cube.
TEST(Robot, FingersStaySymmetricWhileSqueezing) {
  Scene s;
  const Eigen::Vector3d off_centre = s.cube() + Eigen::Vector3d(0, 0.015, 0);  // the cube 1.5 cm off in -y
  for (int i = 0; i < 30; ++i) s.ControlStep(Towards(s, off_centre + Eigen::Vector3d(0, 0, 0.1), -1));
  for (int i = 0; i < 20; ++i) s.ControlStep(Towards(s, off_centre, -1));
  for (int i = 0; i < 10; ++i) s.ControlStep(Action(0, 0, 0, 0, 1));
  for (int i = 0; i < 10; ++i) s.ControlStep(Action(0, 0, 1, 0, 1));
  double max_offset = 0.0, max_mismatch = 0.0;
  for (int i = 0; i < 16; ++i) {
    s.ControlStep(Action(0, (i / 4) % 2 == 0 ? 1 : -1, 0, 0, 1));
    const Eigen::Vector3d p_GC = s.robot->X_WG().inverse() * s.cube();
    max_offset = std::max(max_offset, std::abs(p_GC.y()));
    const double mismatch = s.robot->body()->getJointPos(0) - s.robot->body()->getJointPos(1);
    max_mismatch = std::max(max_mismatch, std::abs(mismatch));
  }
  EXPECT_GT(s.cube().z(), 0.1);
  EXPECT_LT(max_offset, 2e-3);
  EXPECT_LT(max_mismatch, 2e-3);
}

TEST(Robot, PusherMovesInThePlane) {
  RobotConfig rc;
  rc.kind = "pusher";
  rc.actions = {"x", "y"};
  rc.home_position_m = {-0.1, 0.0, 0.01};
  Scene s(rc);
  Eigen::VectorXf a(2);
  a << 1.0, 0.0;
  for (int i = 0; i < 10; ++i) s.ControlStep(a);
  // The pusher reached the cube (at x = 0.05, half size 0.02) and pushed it along +x.
  EXPECT_GT(s.cube().x(), 0.06);
  EXPECT_NEAR(s.robot->X_WG().translation().z(), 0.01, 3e-3);
}

TEST(Robot, ResetPoseMovesTheRobotAndItsTarget) {
  for (const std::string& kind : std::vector<std::string>{"gripper", "pusher"}) {
    RobotConfig rc;
    rc.kind = kind;
    rc.actions = kind == "pusher" ? std::vector<std::string>{"x", "y"} : rc.actions;
    Scene s(rc);
    const Eigen::Vector3d p_WG(-0.2, 0.15, 0.1);
    s.robot->ResetPose(p_WG, 0.5);
    EXPECT_NEAR((s.robot->X_WG().translation() - p_WG).norm(), 0.0, 1e-12) << kind;
    EXPECT_NEAR(s.robot->yaw(), 0.5, 1e-12) << kind;
    EXPECT_EQ(s.robot->target_position(), p_WG) << kind;
    // It holds the new pose (no pull back towards home) and later actions move it from there.
    const Eigen::VectorXf zero = Eigen::VectorXf::Zero(rc.action_dim());
    for (int i = 0; i < 10; ++i) s.ControlStep(zero);
    EXPECT_NEAR((s.robot->X_WG().translation() - p_WG).norm(), 0.0, 2e-3) << kind;
    Eigen::VectorXf ax = zero;
    ax[1] = -1.0;  // y
    for (int i = 0; i < 5; ++i) s.ControlStep(ax);
    for (int i = 0; i < 5; ++i) s.ControlStep(zero);
    EXPECT_NEAR(s.robot->X_WG().translation().y(), 0.15 - 5 * rc.max_delta_pos_m, 2e-3) << kind;
  }
  // The workspace box clamps the requested pose.
  Scene s;
  s.robot->ResetPose(Eigen::Vector3d(0.0, 0.0, 2.0), 0.0);
  EXPECT_NEAR(s.robot->X_WG().translation().z(), s.robot->config().workspace_max_m[2], 1e-12);
}

// position_actions: absolute: x, y are the target position (the workspace box on [-1, 1]), reached at
// max_delta_pos_m per step at most; HoldAction keeps the pusher still; the same action repeated does not
// drift (a delta action repeated moves the pusher every step).
TEST(Robot, AbsolutePositionActionsAreRateLimitedTargets) {
  RobotConfig rc;
  rc.kind = "pusher";
  rc.actions = {"x", "y"};
  rc.position_actions = "absolute";
  rc.home_position_m = {-0.2, 0.2, 0.01};
  rc.workspace_min_m = {-0.4, -0.3, 0.0};
  rc.workspace_max_m = {0.4, 0.5, 0.2};
  EXPECT_DOUBLE_EQ(rc.NormalizedPosition(0, -0.4), -1.0);
  EXPECT_DOUBLE_EQ(rc.NormalizedPosition(1, 0.1), 0.0);
  EXPECT_DOUBLE_EQ(rc.PositionOfAction(1, rc.NormalizedPosition(1, 0.37)), 0.37);
  Scene s(rc);
  const Eigen::VectorXf hold = rc.HoldAction(s.robot->X_WG().translation());
  EXPECT_NEAR(hold[0], rc.NormalizedPosition(0, -0.2), 1e-6);
  EXPECT_NEAR(hold[1], rc.NormalizedPosition(1, 0.2), 1e-6);
  for (int i = 0; i < 10; ++i) s.ControlStep(hold);
  EXPECT_NEAR((s.robot->X_WG().translation().head<2>() - Eigen::Vector2d(-0.2, 0.2)).norm(), 0.0, 2e-3);
  // A goal 0.1 m away along -y: one step moves the target by max_delta_pos_m only.
  Eigen::VectorXf goal(2);
  goal << static_cast<float>(rc.NormalizedPosition(0, -0.2)), static_cast<float>(rc.NormalizedPosition(1, 0.1));
  s.ControlStep(goal);
  EXPECT_NEAR(s.robot->target_position().y(), 0.2 - rc.max_delta_pos_m, 1e-6);
  EXPECT_NEAR(s.robot->target_position().x(), -0.2, 1e-6);
  // Repeated, it settles on the goal and stays there.
  for (int i = 0; i < 20; ++i) s.ControlStep(goal);
  EXPECT_NEAR(s.robot->X_WG().translation().y(), 0.1, 2e-3);
  EXPECT_NEAR(s.robot->X_WG().translation().x(), -0.2, 2e-3);
  EXPECT_NEAR(s.robot->target_position().y(), 0.1, 1e-6);
  // Delta actions (the default) have zero as their hold action.
  RobotConfig delta = rc;
  delta.position_actions = "delta";
  EXPECT_EQ(delta.HoldAction(Eigen::Vector3d(0.3, 0.3, 0.0)), Eigen::VectorXf::Zero(2));
}

TEST(Robot, RejectsWrongActionSize) {
  Scene s;
  EXPECT_THROW(s.robot->SetAction(Eigen::VectorXf::Zero(3)), std::invalid_argument);
}

TEST(Robot, SameActionsGiveBitIdenticalStates) {
  auto run = [] {
    Scene s;
    std::vector<Eigen::VectorXd> states;
    for (int i = 0; i < 30; ++i) {
      s.ControlStep(Towards(s, s.cube() + Eigen::Vector3d(0, 0, i < 15 ? 0.0 : 0.1), i < 12 ? -1 : 1));
      states.push_back(s.world.FlatState());
    }
    return states;
  };
  const auto a = run(), b = run();
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].size(), b[i].size());
    EXPECT_EQ(0, std::memcmp(a[i].data(), b[i].data(), sizeof(double) * a[i].size())) << "step " << i;
  }
}

}  // namespace
}  // namespace difftop
