// open_drawer: the drawer's joint (Coulomb friction, limits, no drift), the success predicate and metric
// on hand-placed states, the privileged state, the randomization, and the class's config checks.
#include "tasks/open_drawer.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "core/paths.h"
#include "envs/env.h"
#include "tasks/common.h"
#include "tasks/registry.h"
#include "tests/tasks/task_config_testing.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

constexpr double kRangeM = 0.18;  // joint range of the shipped config

// The shipped config with the joint friction fixed at `friction_n` (its randomization collapsed).
TaskConfig ConfigWithFriction(double friction_n) {
  TaskConfig config = LoadTaskConfig("open_drawer");
  config.randomization.at("joint_friction_n") = RangeConfig{{friction_n}, {friction_n}, {}};
  return config;
}

// A scene built by the task for `seed`, not stepped.
struct Built {
  explicit Built(const TaskConfig& config, uint64_t seed = 3) : task(config), scene(config) {
    Rng rng(seed);
    task.BuildScene(&scene, &rng);
  }
  OpenDrawer task;
  Scene scene;
};

// Steps the physics for `seconds` with a constant force `force_n` along the joint axis on the drawer's
// centre of mass (the robot holds its home pose, far from the drawer).
void PushFor(Built* b, double force_n, double seconds) {
  btRigidBody* drawer = b->scene.body("drawer");
  const Eigen::Vector3d f = force_n * b->task.Axis_W(b->scene);
  const int steps = static_cast<int>(std::lround(seconds / b->scene.world().dt()));
  for (int i = 0; i < steps; ++i) {
    drawer->applyCentralForce(btVector3(f.x(), f.y(), f.z()));
    b->scene.world().Step();
  }
}

// Moves the drawer by hand to joint position q (from its closed pose along the axis).
void PlaceDrawer(Built* b, const Eigen::Isometry3d& X_WD0, double q) {
  Eigen::Isometry3d X_WD = X_WD0;
  X_WD.translation() += q * b->task.Axis_W(b->scene);
  b->scene.body("drawer")->setWorldTransform(ToBullet(X_WD));
}

TEST(OpenDrawer, ClosedDrawerDoesNotMoveByItself) {
  Built b(ConfigWithFriction(2.0));
  const Eigen::Isometry3d X_WD0 = b.scene.X_WO("drawer");
  PushFor(&b, 0.0, 2.0);
  EXPECT_NEAR(b.task.JointPosition(b.scene), 0.0, 1e-4);
  // The slide carries the drawer's weight: it neither sags nor tilts.
  const Eigen::Isometry3d X_WD = b.scene.X_WO("drawer");
  EXPECT_LT((X_WD.translation() - X_WD0.translation()).norm(), 5e-4);
  EXPECT_LT(Eigen::AngleAxisd(X_WD.linear() * X_WD0.linear().transpose()).angle(), 2e-3);
}

TEST(OpenDrawer, FrictionStopsASlidingDrawerAndItStaysWhereItStopped) {
  const double friction_n = 2.0, mass_kg = 0.5, force_n = 5.0, t = 0.1;
  Built b(ConfigWithFriction(friction_n));
  PushFor(&b, force_n, t);
  // Pushed: a = (F - f) / m for t; then friction alone decelerates it at f / m until it stops, at
  // a t^2 / 2 + (a t)^2 / (2 f / m) = 0.03 + 0.045 m, well inside the range.
  const double a = (force_n - friction_n) / mass_kg;
  const double expected = 0.5 * a * t * t + (a * t) * (a * t) / (2.0 * friction_n / mass_kg);
  PushFor(&b, 0.0, 1.0);
  const double q_rest = b.task.JointPosition(b.scene);
  EXPECT_NEAR(q_rest, expected, 0.1 * expected);
  PushFor(&b, 0.0, 1.0);  // nothing pulls it back or further
  EXPECT_NEAR(b.task.JointPosition(b.scene), q_rest, 1e-4);
}

TEST(OpenDrawer, FrictionHoldsAForceBelowItAndResistsOneAbove) {
  const double friction_n = 4.0, mass_kg = 0.5;
  {
    Built b(ConfigWithFriction(friction_n));
    PushFor(&b, 0.8 * friction_n, 1.0);
    EXPECT_NEAR(b.task.JointPosition(b.scene), 0.0, 1e-4);
  }
  {
    // Twice the friction force: acceleration (F - f) / m, so q = (F - f) t^2 / (2 m) after t seconds.
    Built b(ConfigWithFriction(friction_n));
    const double t = 0.1, force_n = 2.0 * friction_n;
    PushFor(&b, force_n, t);
    const double expected = (force_n - friction_n) * t * t / (2.0 * mass_kg);
    EXPECT_NEAR(b.task.JointPosition(b.scene), expected, 0.1 * expected);
  }
}

TEST(OpenDrawer, SlideStopsAtItsLimits) {
  Built b(ConfigWithFriction(4.0));
  PushFor(&b, -30.0, 0.5);  // pushing it further in
  EXPECT_NEAR(b.task.JointPosition(b.scene), 0.0, 2e-3);
  PushFor(&b, 30.0, 1.0);  // pulling it out hard
  EXPECT_NEAR(b.task.JointPosition(b.scene), kRangeM, 2e-3);
  PushFor(&b, 30.0, 0.5);
  EXPECT_NEAR(b.task.JointPosition(b.scene), kRangeM, 2e-3);
}

TEST(OpenDrawer, PullingWithTheGripperOpensItAndStopsAtTheLimit) {
  const TaskConfig config = LoadTaskConfig("open_drawer");
  Env env(MakeTask(config), EnvOptions{});
  env.Reset(5);
  const auto& task = static_cast<const OpenDrawer&>(env.task());
  std::unique_ptr<Expert> expert = task.MakeExpert();
  Rng rng(1);
  expert->Reset(&rng);
  // The expert grasps and starts pulling: the drawer opens while the gripper holds the handle.
  int t = 0;
  for (; t < config.horizon_steps && task.JointPosition(env.scene()) < 0.05; ++t)
    env.Step(expert->Act(env.scene()));
  ASSERT_GE(task.JointPosition(env.scene()), 0.05)
      << "the expert did not open the drawer in " << t << " steps";
  EXPECT_TRUE(env.scene().RobotTouches("drawer"));
  EXPECT_LT(env.scene().robot().finger_opening(), 0.02);  // closed on the 12 mm grip
  // Now pull well beyond the upper limit with the gripper closed: the drawer stops at the limit.
  const Robot& robot = env.scene().robot();
  for (int k = 0; k < 20 && t < config.horizon_steps; ++k, ++t) {
    const Eigen::Vector3d far = task.GripCentre(env.scene()) + 0.3 * task.Axis_W(env.scene());
    env.Step(ActionTowards(robot, far, robot.yaw(), 1.0));
  }
  EXPECT_NEAR(task.JointPosition(env.scene()), kRangeM, 3e-3);
}

TEST(OpenDrawer, SuccessAndMetricOnHandPlacedStates) {
  Built b(LoadTaskConfig("open_drawer"));
  const Eigen::Isometry3d X_WD0 = b.scene.X_WO("drawer");
  EXPECT_DOUBLE_EQ(b.task.success_position_m(), 0.9 * kRangeM);
  struct Case {
    double q;
    bool success;
  };
  for (const Case& c : {Case{0.0, false}, Case{0.05, false}, Case{0.9 * kRangeM - 1e-4, false},
                        Case{0.9 * kRangeM + 1e-4, true}, Case{kRangeM, true}}) {
    PlaceDrawer(&b, X_WD0, c.q);
    EXPECT_NEAR(b.task.JointPosition(b.scene), c.q, 1e-12);
    EXPECT_EQ(b.task.Success(b.scene), c.success) << "q = " << c.q;
    EXPECT_NEAR(b.task.Metrics(b.scene).at("open_fraction"), c.q / kRangeM, 1e-12);
  }
  // A sideways displacement (across the axis) does not count as opening.
  Eigen::Isometry3d X_WD = X_WD0;
  X_WD.translation() += 0.05 * (X_WD0.linear() * Eigen::Vector3d::UnitY());
  b.scene.body("drawer")->setWorldTransform(ToBullet(X_WD));
  EXPECT_NEAR(b.task.JointPosition(b.scene), 0.0, 1e-12);
}

TEST(OpenDrawer, SuccessThresholdFollowsTheConfig) {
  TaskConfig config = LoadTaskConfig("open_drawer");
  config.success.at("open_fraction") = 0.5;
  Built b(config);
  const Eigen::Isometry3d X_WD0 = b.scene.X_WO("drawer");
  EXPECT_DOUBLE_EQ(b.task.success_position_m(), 0.5 * kRangeM);
  PlaceDrawer(&b, X_WD0, 0.51 * kRangeM);
  EXPECT_TRUE(b.task.Success(b.scene));
  PlaceDrawer(&b, X_WD0, 0.49 * kRangeM);
  EXPECT_FALSE(b.task.Success(b.scene));
}

TEST(OpenDrawer, PrivilegedStateLayout) {
  Built b(LoadTaskConfig("open_drawer"), 8);
  const Eigen::Isometry3d X_WK = b.scene.X_WO("cabinet");
  const double q = 0.07;
  PlaceDrawer(&b, b.scene.X_WO("drawer"), q);
  const Eigen::VectorXf s = b.task.PrivilegedState(b.scene);
  ASSERT_EQ(s.size(), 11);
  // The grip's centre is (0.168, 0, 0.03) in the drawer frame, which is K raised by 0.065 when closed.
  const Eigen::Vector3d axis_W = X_WK.linear() * Eigen::Vector3d::UnitX();
  const Eigen::Vector3d p_WH = X_WK * Eigen::Vector3d(0.168, 0.0, 0.095) + q * axis_W;
  EXPECT_LT((s.segment<3>(0).cast<double>() - p_WH).norm(), 1e-6);
  EXPECT_LT((s.segment<3>(3).cast<double>() - axis_W).norm(), 1e-6);
  EXPECT_NEAR(s[6], q, 1e-6);
  EXPECT_NEAR(s[7], q / kRangeM, 1e-6);
  const Eigen::Vector3d rel = p_WH - b.scene.robot().X_WG().translation();
  EXPECT_LT((s.segment<3>(8).cast<double>() - rel).norm(), 1e-6);
  EXPECT_NEAR(b.task.grip_thickness_m(), 0.012, 1e-12);
}

TEST(OpenDrawer, RandomizationStaysInItsRangesAndKeepsTheHandleReachable) {
  const TaskConfig config = LoadTaskConfig("open_drawer");
  const RobotConfig& rc = config.robot;
  double min_yaw = 1.0, max_yaw = -1.0;
  for (uint64_t seed = 0; seed < 50; ++seed) {
    Built b(config, seed);
    const Eigen::Isometry3d X_WK = b.scene.X_WO("cabinet");
    const double yaw = YawOf(X_WK);
    EXPECT_GE(X_WK.translation().x(), -0.16);
    EXPECT_LE(X_WK.translation().x(), -0.08);
    EXPECT_GE(X_WK.translation().y(), -0.08);
    EXPECT_LE(X_WK.translation().y(), 0.08);
    EXPECT_GE(yaw, -0.35);
    EXPECT_LE(yaw, 0.35);
    min_yaw = std::min(min_yaw, yaw);
    max_yaw = std::max(max_yaw, yaw);
    EXPECT_GE(b.task.joint_friction_n(), 2.0);
    EXPECT_LE(b.task.joint_friction_n(), 6.0);
    // The drawer starts closed, in its nominal pose relative to the cabinet.
    EXPECT_NEAR(b.task.JointPosition(b.scene), 0.0, 1e-12);
    const Eigen::Isometry3d X_KD = X_WK.inverse() * b.scene.X_WO("drawer");
    EXPECT_LT((X_KD.translation() - Eigen::Vector3d(0, 0, 0.065)).norm(), 1e-12);
    // The grip stays inside the robot's workspace over the whole slide.
    for (double q : {0.0, kRangeM}) {
      const Eigen::Vector3d p = b.task.GripCentre(b.scene) + q * b.task.Axis_W(b.scene);
      for (int i = 0; i < 3; ++i) {
        EXPECT_GT(p[i], rc.workspace_min_m[i] + 0.02) << "seed " << seed;
        EXPECT_LT(p[i], rc.workspace_max_m[i] - 0.02) << "seed " << seed;
      }
    }
  }
  EXPECT_LT(min_yaw, -0.2);  // the range is actually sampled
  EXPECT_GT(max_yaw, 0.2);
}

TEST(OpenDrawer, EpisodeFrictionReachesTheJoint) {
  // A force between two episode frictions opens the drawer only in the low-friction episode.
  for (double friction_n : {2.0, 6.0}) {
    Built b(ConfigWithFriction(friction_n));
    PushFor(&b, 4.0, 0.5);
    if (friction_n < 4.0) {
      EXPECT_GT(b.task.JointPosition(b.scene), 0.05);
    } else {
      EXPECT_NEAR(b.task.JointPosition(b.scene), 0.0, 1e-4);
    }
  }
}

std::string Shipped() { return ReadFile(RepoRoot() + "/tasks/configs/open_drawer.yaml"); }

std::string ErrorOf(const std::string& from, const std::string& to) {
  return testing::TaskConfigErrorOf(testing::EditedTaskYaml("open_drawer", from, to));
}

TEST(OpenDrawer, ClassChecksAreLocatedConfigErrors) {
  // The drawer must end in a box grip, and hang on the cabinet.
  const std::string grip =
      "      - {shape: box, size_m: [0.012, 0.112, 0.012], position_m: [0.168, 0.0, 0.03]}";
  const std::string yaml = Shipped();
  const int drawer_line =
      1 + static_cast<int>(std::count(yaml.begin(), yaml.begin() + yaml.find("  - name: drawer"), '\n'));
  EXPECT_THAT(
      ErrorOf(grip,
              "      - {shape: cylinder, radius_m: 0.006, height_m: 0.11, position_m: [0.168, 0, 0.03]}"),
      StartsWith("bad.yaml:" + std::to_string(drawer_line) +
                 ":5: object 'drawer': open_drawer needs a compound whose last part is a box "
                 "(the handle's grip), found shape 'compound' ending in a 'cylinder'"));
  EXPECT_THAT(
      ErrorOf("  - name: drawer\n    shape: compound", "  - name: drawer\n    shape: box"),
      HasSubstr(
          "open_drawer needs a compound whose last part is a box (the handle's grip), found shape 'box'"));
  EXPECT_THAT(
      ErrorOf("      parent: cabinet", "      parent: table"),
      HasSubstr(
          "object 'drawer': open_drawer needs a 'joint:' whose parent is 'cabinet', found parent 'table'"));
  {
    // Without its joint the drawer would just be a box lying in the cabinet.
    const std::string yaml = Shipped();
    const std::size_t from = yaml.find("    joint:\n"), to = yaml.find("\nrandomization:");
    EXPECT_THAT(ErrorOf(yaml.substr(from, to - from), ""),
                HasSubstr("open_drawer needs a 'joint:' whose parent is 'cabinet', found no joint"));
  }
  EXPECT_THAT(
      ErrorOf("success:\n  open_fraction: 0.9", "success:\n  open_fraction: 1.5"),
      HasSubstr("success.open_fraction = 1.5 is out of range: expected 0.05 <= open_fraction <= 1.0"));
  EXPECT_THAT(ErrorOf("  joint_friction_n: {low: [2.0], high: [6.0]}",
                      "  joint_friction_n: {low: [2.0, 1.0], high: [6.0, 2.0]}"),
              HasSubstr("randomization range 'joint_friction_n' needs 1 values"));
}

}  // namespace
}  // namespace difftop
