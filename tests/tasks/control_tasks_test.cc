// The control tasks (cartpole_swingup, reacher_easy: DeepMind Control's, in Bullet, without the gripper):
// dm_control's tolerance(), the tasks' sign conventions against the rendered bodies, their actuation,
// the no-gripper robot, and the scripted experts' full-episode returns on DMC's 1000-step episodes.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

#include "core/errors.h"
#include "envs/env.h"
#include "tasks/cartpole_swingup.h"
#include "tasks/control_rewards.h"
#include "tasks/reacher_easy.h"
#include "tasks/registry.h"
#include "tests/tasks/task_config_testing.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;

// The world pose of the visual called `name`.
Eigen::Isometry3d VisualPose(const Scene& scene, const std::string& name) {
  const auto& visuals = scene.world().visuals();
  for (std::size_t i = 0; i < visuals.size(); ++i) {
    if (visuals[i].name == name) return ToEigen(scene.world().VisualPose(static_cast<int>(i)));
  }
  ADD_FAILURE() << "no visual " << name;
  return Eigen::Isometry3d::Identity();
}

// The expert's return over a whole episode (no early stop), and whether it ended in success.
std::pair<double, bool> ExpertReturn(const std::string& task, uint64_t seed) {
  const TaskConfig config = LoadTaskConfig(task);
  Env env(MakeTask(config), EnvOptions{});
  env.Reset(seed);
  std::unique_ptr<Expert> expert = env.task().MakeExpert();
  Rng rng(1);
  expert->Reset(&rng);
  double total = 0.0;
  while (true) {
    const StepResult r = env.Step(expert->Act(env.scene()));
    total += r.reward;
    if (r.done) return {total, r.info.success};
  }
}

TEST(Tolerance, MatchesDmControl) {
  // Inside the bounds: 1; outside with margin 0: 0.
  EXPECT_EQ(Tolerance(0.3, 0.0, 0.5, 0.0, Sigmoid::kGaussian, 0.1), 1.0);
  EXPECT_EQ(Tolerance(0.6, 0.0, 0.5, 0.0, Sigmoid::kGaussian, 0.1), 0.0);
  // At the margin: value_at_margin; the gaussian at half the margin: 0.1^(1/4).
  EXPECT_NEAR(Tolerance(2.0, 0.0, 0.0, 2.0, Sigmoid::kGaussian, 0.1), 0.1, 1e-12);
  EXPECT_NEAR(Tolerance(-1.0, 0.0, 0.0, 2.0, Sigmoid::kGaussian, 0.1), std::pow(0.1, 0.25), 1e-12);
  // Quadratic with value 0 at the margin: 1 - d^2, and 0 beyond.
  EXPECT_NEAR(Tolerance(0.5, 0.0, 0.0, 1.0, Sigmoid::kQuadratic, 0.0), 0.75, 1e-12);
  EXPECT_EQ(Tolerance(1.5, 0.0, 0.0, 1.0, Sigmoid::kQuadratic, 0.0), 0.0);
  EXPECT_NEAR(Tolerance(1.25, 0.0, 1.0, 1.0, Sigmoid::kLinear, 0.5), 0.875, 1e-12);
  EXPECT_THROW(Tolerance(0.0, 1.0, 0.0, 1.0, Sigmoid::kGaussian, 0.1), std::invalid_argument);
  EXPECT_THROW(Tolerance(0.0, 0.0, 0.0, 1.0, Sigmoid::kGaussian, 0.0), std::invalid_argument);
}

TEST(CartpoleSwingup, StartsHangingAndItsAngleIsThePolesRenderedTilt) {
  Env env(MakeTask("cartpole_swingup"), EnvOptions{});
  EXPECT_EQ(env.action_dim(), 1);
  const Observation obs = env.Reset(4);
  ASSERT_EQ(obs.state.size(), 5);
  EXPECT_LT(obs.state[1], -0.99);  // cos(theta): hanging down
  const auto& task = dynamic_cast<const CartpoleSwingup&>(env.task());
  // Push for a while: the cart moves to +x, and the pole swings; DMC's cos = R_zz, sin = R_xz.
  for (int t = 0; t < 40; ++t) env.Step(Eigen::VectorXf::Constant(1, 1.0f));
  EXPECT_GT(task.cart_position(), 0.1);
  EXPECT_GT(task.cart_velocity(), 0.0);
  const Eigen::Matrix3d R = VisualPose(env.scene(), "pole").linear();
  EXPECT_NEAR(R(2, 2), std::cos(task.pole_angle()), 1e-9);
  EXPECT_NEAR(R(0, 2), std::sin(task.pole_angle()), 1e-9);
  EXPECT_GT(std::abs(std::sin(task.pole_angle())), 0.05);
  // The pole's centre is half its length from the hinge at the cart's centre.
  const Eigen::Vector3d hinge = VisualPose(env.scene(), "cart").translation();
  EXPECT_NEAR((VisualPose(env.scene(), "pole").translation() - hinge).norm(), 0.5, 1e-9);
}

TEST(CartpoleSwingup, DenseRewardIsDmcsSmoothReward) {
  Env env(MakeTask("cartpole_swingup"), EnvOptions{});
  env.Reset(0);
  const StepResult r = env.Step(Eigen::VectorXf::Constant(1, 0.5f));
  const auto& task = dynamic_cast<const CartpoleSwingup&>(env.task());
  const double upright = (std::cos(task.pole_angle()) + 1.0) / 2.0;
  const double x = task.cart_position(), w = task.pole_velocity();
  const double centered = (1.0 + std::exp(-0.5 * std::pow(x / 2.0, 2) * (-2.0 * std::log(0.1)))) / 2.0;
  const double small_control = (4.0 + (1.0 - 0.25)) / 5.0;
  const double small_velocity = (1.0 + std::exp(-0.5 * std::pow(w / 5.0, 2) * (-2.0 * std::log(0.1)))) / 2.0;
  EXPECT_NEAR(r.reward, upright * centered * small_control * small_velocity, 1e-12);
  EXPECT_LT(r.reward, 0.01);  // hanging down: upright ~ 0
}

TEST(ReacherEasy, FingertipIsTheRenderedFingerAndTorquesTurnTheJoints) {
  Env env(MakeTask("reacher_easy"), EnvOptions{});
  EXPECT_EQ(env.action_dim(), 2);
  env.Reset(2);
  const auto& task = dynamic_cast<const ReacherEasy&>(env.task());
  const double q0 = task.joint_position(0);
  for (int t = 0; t < 5; ++t) env.Step(Eigen::Vector2f(1.0f, 0.0f));
  EXPECT_GT(task.joint_position(0), q0 + 0.01);
  EXPECT_GT(task.joint_velocity(0), 0.0);
  EXPECT_NEAR(VisualPose(env.scene(), "finger").translation().x(), task.Fingertip(env.scene()).x(), 1e-9);
  EXPECT_NEAR(VisualPose(env.scene(), "finger").translation().y(), task.Fingertip(env.scene()).y(), 1e-9);
  // The target lies where DMC puts it: 5 to 20 cm from the shoulder.
  const double r = task.TargetCentre(env.scene()).head<2>().norm();
  EXPECT_GE(r, 0.05);
  EXPECT_LE(r, 0.2);
}

TEST(ReacherEasy, RewardIsOneExactlyWhenTheFingertipIsWithinTheRadii) {
  Env env(MakeTask("reacher_easy"), EnvOptions{});
  env.Reset(3);
  const auto& task = dynamic_cast<const ReacherEasy&>(env.task());
  EXPECT_NEAR(task.radii(), 0.06, 1e-12);
  std::unique_ptr<Expert> expert = task.MakeExpert();
  Rng rng(1);
  expert->Reset(&rng);
  for (int t = 0; t < 200; ++t) {
    const StepResult r = env.Step(expert->Act(env.scene()));
    const double d = (task.TargetCentre(env.scene()) - task.Fingertip(env.scene())).norm();
    EXPECT_EQ(r.reward, d <= 0.06 ? 1.0 : 0.0) << "step " << t << " distance " << d;
    EXPECT_DOUBLE_EQ(r.info.metrics.at("distance_m"), d);
  }
}

TEST(ControlTasks, ExpertsEarnHighReturnsOverDmcsThousandStepEpisodes) {
  // The published TD-MPC returns at 100k steps: cartpole-swingup ~859, reacher-easy ~893 (README).
  for (uint64_t seed : {0, 1, 2}) {
    const auto [cartpole, cartpole_success] = ExpertReturn("cartpole_swingup", seed);
    EXPECT_TRUE(cartpole_success) << "seed " << seed;
    EXPECT_GT(cartpole, 750.0) << "seed " << seed;
    EXPECT_LE(cartpole, 1000.0);
    const auto [reacher, reacher_success] = ExpertReturn("reacher_easy", seed);
    EXPECT_TRUE(reacher_success) << "seed " << seed;
    EXPECT_GT(reacher, 900.0) << "seed " << seed;
    EXPECT_LE(reacher, 1000.0);
    // The variant reacher_hard (DMC's 0.015 m target) by YAML alone.
    const auto [hard, hard_success] = ExpertReturn("reacher_hard", seed);
    EXPECT_TRUE(hard_success) << "seed " << seed;
    EXPECT_GT(hard, 850.0) << "seed " << seed;
    std::cout << "seed " << seed << ": expert return cartpole_swingup " << cartpole << ", reacher_easy " << reacher
              << ", reacher_hard " << hard << "\n";
  }
}

TEST(ControlTasks, WrongActionSizeThrows) {
  Env env(MakeTask("reacher_easy"), EnvOptions{});
  env.Reset(0);
  EXPECT_THROW(env.Step(Eigen::VectorXf::Zero(5)), std::invalid_argument);
}

TEST(ControlTasks, NeedARobotOfKindNoneWithTheirActions) {
  const std::string gripper =
      testing::EditedTaskYaml("cartpole_swingup", "  kind: none\n  actions: [force]", "  kind: pusher\n  actions: [x, y]");
  EXPECT_THAT(testing::TaskConfigErrorOf(gripper), HasSubstr("robot: {kind: none, actions: [force]}"));
  EXPECT_THAT(testing::TaskConfigErrorOf(gripper), HasSubstr("bad.yaml:"));
  const std::string actions = testing::EditedTaskYaml("reacher_easy", "[shoulder, wrist]", "[shoulder, elbow]");
  EXPECT_THAT(testing::TaskConfigErrorOf(actions), HasSubstr("actions: [shoulder, wrist]"));
  const std::string twice = testing::EditedTaskYaml("reacher_easy", "[shoulder, wrist]", "[wrist, wrist]");
  EXPECT_THAT(testing::TaskConfigErrorOf(twice), HasSubstr("duplicate-free list of the task's action names"));
  const std::string pole = testing::EditedTaskYaml("cartpole_swingup", "    mass_kg: 0.1", "    mass_kg: 0.0");
  EXPECT_THAT(testing::TaskConfigErrorOf(pole), HasSubstr("object 'pole' must be a dynamic capsule"));
  // The gripper tasks still reject names that are not theirs.
  const std::string lift = testing::EditedTaskYaml("lift_cube", "[x, y, z, yaw, gripper]", "[force]");
  EXPECT_THAT(testing::TaskConfigErrorOf(lift), HasSubstr("force"));
}

TEST(ControlTasks, RobotOfKindNoneIsInert) {
  RobotConfig rc;
  rc.kind = "none";
  rc.actions = {"force"};
  PhysicsConfig physics;
  World world(physics);
  Robot robot(rc, &world);
  EXPECT_FALSE(robot.has_body());
  EXPECT_EQ(world.visuals().size(), 0u);
  robot.SetAction(Eigen::VectorXf::Constant(1, 1.0f));
  robot.ApplySubstep(1, 1);
  EXPECT_TRUE(robot.X_WG().translation().isApprox(Eigen::Vector3d(0.0, 0.0, 0.25)));
  EXPECT_EQ(robot.Proprio().size(), Robot::kProprioDim);
  EXPECT_THROW(robot.SetAction(Eigen::VectorXf::Zero(2)), std::invalid_argument);
}

}  // namespace
}  // namespace difftop
