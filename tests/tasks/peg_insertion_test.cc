// peg_insertion: the hole's geometry, the success predicate and metrics on hand-placed states (and
// physically: a peg dropped into the hole, onto a wall, or turned too far to fit), the reset
// distribution, configuration errors, and the expert's corrections when the scene is perturbed.
#include "tasks/peg_insertion.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "envs/env.h"
#include "tasks/common.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;

void Place(Scene* scene, const std::string& name, const Eigen::Isometry3d& X_WO) {
  btRigidBody* body = scene->body(name);
  body->setWorldTransform(ToBullet(X_WO));
  body->setInterpolationWorldTransform(ToBullet(X_WO));
  body->setLinearVelocity(btVector3(0, 0, 0));
  body->setAngularVelocity(btVector3(0, 0, 0));
}

Eigen::VectorXf Hold(const Env& env) {
  const Robot& robot = env.scene().robot();
  return ActionTowards(robot, robot.X_WG().translation(), robot.yaw(), -1.0);
}

class PegInsertionTest : public ::testing::Test {
 protected:
  PegInsertionTest() : env_(MakeTask(LoadTaskConfig("peg_insertion")), EnvOptions{}) { env_.Reset(0); }
  const PegInsertion& task() const { return dynamic_cast<const PegInsertion&>(env_.task()); }
  // The peg's pose whose bottom-face centre is at p_HB in the hole frame, turned by `yaw` about the
  // hole's axis and tilted by `tilt` about the hole's x axis.
  Eigen::Isometry3d PegAt(const Eigen::Vector3d& p_HB, double yaw = 0.0, double tilt = 0.0) const {
    Eigen::Isometry3d X_HP = Eigen::Isometry3d::Identity();
    X_HP.linear() =
        (Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()))
            .toRotationMatrix();
    X_HP.translation() = p_HB + X_HP.linear() * Eigen::Vector3d(0, 0, 0.5 * task().peg_height());
    return task().X_WH(env_.scene()) * X_HP;
  }
  // Settles the scene for `steps` control steps with the gripper open at its pose; returns the last info.
  StepInfo Settle(int steps) {
    StepResult r;
    for (int t = 0; t < steps; ++t) r = env_.Step(Hold(env_));
    return r.info;
  }
  Env env_;
};

TEST(PegInsertionShape, FourWallsAroundASquareHole) {
  const ShapeConfig s = PegInsertion::HoleBlockShape({0.1, 0.12, 0.04}, 0.03);
  EXPECT_EQ(s.shape, "compound");
  ASSERT_EQ(s.parts.size(), 4u);
  // Walls at +-x span the block along y; walls at +-y fill the gap between them.
  for (int i = 0; i < 2; ++i) {
    const double sign = i == 0 ? 1.0 : -1.0;
    EXPECT_EQ(s.parts[i].size_m, (std::array<double, 3>{0.035, 0.12, 0.04}));
    EXPECT_NEAR(s.parts[i].position_m[0], sign * 0.0325, 1e-12);
    EXPECT_EQ(s.parts[i].position_m[1], 0.0);
    EXPECT_NEAR(s.parts[2 + i].size_m[0], 0.03, 1e-12);
    EXPECT_NEAR(s.parts[2 + i].size_m[1], 0.045, 1e-12);
    EXPECT_NEAR(s.parts[2 + i].position_m[1], sign * 0.0375, 1e-12);
    EXPECT_EQ(s.parts[2 + i].position_m[0], 0.0);
    // Inner faces bound the hole (half side 0.015); outer faces are the block's.
    EXPECT_NEAR(std::abs(s.parts[i].position_m[0]) - 0.5 * s.parts[i].size_m[0], 0.015, 1e-12);
    EXPECT_NEAR(std::abs(s.parts[2 + i].position_m[1]) - 0.5 * s.parts[2 + i].size_m[1], 0.015, 1e-12);
  }
  const btVector3 h = ShapeHalfExtents(s);
  EXPECT_NEAR(h.x(), 0.05, 1e-12);
  EXPECT_NEAR(h.y(), 0.06, 1e-12);
  EXPECT_NEAR(h.z(), 0.02, 1e-12);
}

TEST_F(PegInsertionTest, MetricsOfHandPlacedPegs) {
  Place(&env_.scene(), "peg", PegAt({0.003, -0.004, -0.02}));
  std::map<std::string, double> m = task().Metrics(env_.scene());
  EXPECT_NEAR(m.at("insertion_depth_m"), 0.02, 1e-12);
  EXPECT_NEAR(m.at("xy_misalignment_m"), 0.005, 1e-12);
  EXPECT_FALSE(task().Success(env_.scene()));  // 2 cm < 2.5 cm
  Place(&env_.scene(), "peg", PegAt({0.001, 0.0, -0.026}));
  EXPECT_NEAR(task().InsertionDepth(env_.scene()), 0.026, 1e-12);
  EXPECT_TRUE(task().Success(env_.scene()));
  Place(&env_.scene(), "peg", PegAt({0.0, 0.0, 0.01}));  // above the hole
  EXPECT_NEAR(task().InsertionDepth(env_.scene()), -0.01, 1e-12);
  // Standing on the table beside the block: its bottom is 4 cm below the hole's top, but outside the
  // footprint, so it counts as not inserted.
  Place(&env_.scene(), "peg", PegAt({0.08, 0.0, -task().hole_depth()}));
  m = task().Metrics(env_.scene());
  EXPECT_EQ(m.at("insertion_depth_m"), 0.0);
  EXPECT_NEAR(m.at("xy_misalignment_m"), 0.08, 1e-12);
  EXPECT_FALSE(task().Success(env_.scene()));
  // Just outside the footprint along y.
  Place(&env_.scene(), "peg", PegAt({0.0, 0.5 * task().hole_side() + 1e-4, -0.03}));
  EXPECT_EQ(task().InsertionDepth(env_.scene()), 0.0);
}

TEST_F(PegInsertionTest, TiltBeyondTheLimitIsNotASuccess) {
  Place(&env_.scene(), "peg", PegAt({0.0, 0.0, -0.03}, 0.0, 0.19));
  EXPECT_NEAR(task().PegTilt(env_.scene()), 0.19, 1e-9);
  EXPECT_TRUE(task().Success(env_.scene()));
  Place(&env_.scene(), "peg", PegAt({0.0, 0.0, -0.03}, 0.0, 0.21));
  EXPECT_FALSE(task().Success(env_.scene()));
}

TEST_F(PegInsertionTest, APegDroppedIntoTheHoleReachesTheTable) {
  Place(&env_.scene(), "peg", PegAt({0.0, 0.0, 0.005}, 0.03));
  const StepInfo info = Settle(8);
  EXPECT_NEAR(info.metrics.at("insertion_depth_m"), task().hole_depth(), 2e-3);
  EXPECT_LT(info.metrics.at("xy_misalignment_m"), 0.5 * task().hole_side());
  EXPECT_TRUE(info.success);
}

TEST_F(PegInsertionTest, APegOnAWallStaysOnTop) {
  const double wall_centre = 0.5 * (0.5 * task().hole_side() + 0.05);  // the block is 10 cm across
  Place(&env_.scene(), "peg", PegAt({wall_centre, 0.0, 0.002}));
  const StepInfo info = Settle(8);
  EXPECT_NEAR(task().PegBottom(env_.scene()).z(), task().X_WH(env_.scene()).translation().z(), 2e-3);
  EXPECT_EQ(info.metrics.at("insertion_depth_m"), 0.0);
  EXPECT_FALSE(info.success);
}

TEST_F(PegInsertionTest, APegTurnedAnEighthDoesNotFit) {
  // Its diagonal (width * sqrt(2)) exceeds the hole's side: it rests on the rim.
  ASSERT_GT(task().peg_width() * std::sqrt(2.0), task().hole_side());
  Place(&env_.scene(), "peg", PegAt({0.0, 0.0, 0.002}, M_PI / 4));
  const StepInfo info = Settle(8);
  EXPECT_LT(std::abs(info.metrics.at("insertion_depth_m")), 2e-3);
  EXPECT_FALSE(info.success);
}

TEST_F(PegInsertionTest, ResetsSampleTheGeometryAndKeepThePegClear) {
  const TaskConfig& c = env_.config();
  for (uint64_t seed = 0; seed < 30; ++seed) {
    env_.Reset(seed);
    const double w = task().peg_width(), h = task().peg_height();
    EXPECT_GE(w, c.randomization.at("peg_width_m").low[0]);
    EXPECT_LE(w, c.randomization.at("peg_width_m").high[0]);
    EXPECT_GE(h, c.randomization.at("peg_height_m").low[0]);
    EXPECT_LE(h, c.randomization.at("peg_height_m").high[0]);
    EXPECT_NEAR(task().hole_side(), w + c.success.at("clearance_m"), 1e-12);
    EXPECT_EQ(task().hole_depth(), 0.04);
    // The peg stands on the table; its collision box has the sampled size.
    const Eigen::Isometry3d X_WP = env_.scene().X_WO("peg");
    EXPECT_NEAR(X_WP.translation().z(), 0.5 * h, 1e-3);
    EXPECT_LT(task().PegTilt(env_.scene()), 1e-3);
    btVector3 lo, hi;
    env_.scene().body("peg")->getCollisionShape()->getAabb(btTransform::getIdentity(), lo, hi);
    EXPECT_NEAR(hi.x() - lo.x(), w, 2e-3);  // the AABB includes Bullet's contact margin
    EXPECT_NEAR(hi.z() - lo.z(), h, 2e-3);
    const Eigen::Vector3d p_hole = task().X_WH(env_.scene()).translation();
    EXPECT_NEAR(p_hole.z(), 0.04, 1e-9);
    EXPECT_GE((X_WP.translation() - p_hole).head<2>().norm(),
              std::hypot(0.05, 0.05) + w / std::sqrt(2.0) + 0.03 - 1e-3);
    EXPECT_EQ(task().InsertionDepth(env_.scene()), 0.0);
    EXPECT_FALSE(task().Success(env_.scene()));
  }
}

TEST_F(PegInsertionTest, PrivilegedStateLayout) {
  const Eigen::VectorXf s = task().PrivilegedState(env_.scene());
  ASSERT_EQ(s.size(), 29);
  ASSERT_EQ(PegInsertion::kStateDim, 29);
  const Eigen::Vector3f p_peg = env_.scene().X_WO("peg").translation().cast<float>();
  const Eigen::Vector3f p_hole = task().X_WH(env_.scene()).translation().cast<float>();
  const Eigen::Vector3f p_tcp = env_.scene().robot().X_WG().translation().cast<float>();
  const Eigen::Vector3f p_bottom = task().PegBottom(env_.scene()).cast<float>();
  EXPECT_TRUE(s.segment<3>(0).isApprox(p_peg));
  EXPECT_NEAR(s.segment<4>(3).norm(), 1.0f, 1e-5f);
  EXPECT_GE(s[6], 0.0f);
  EXPECT_TRUE(s.segment<3>(7).isApprox(p_hole));
  EXPECT_NEAR(s.segment<4>(10).norm(), 1.0f, 1e-5f);
  EXPECT_FLOAT_EQ(s[14], static_cast<float>(task().peg_width()));
  EXPECT_FLOAT_EQ(s[15], static_cast<float>(task().peg_height()));
  EXPECT_FLOAT_EQ(s[16], static_cast<float>(task().hole_side()));
  EXPECT_TRUE(s.segment<3>(17).isApprox(p_peg - p_tcp, 1e-5f));
  EXPECT_TRUE(s.segment<3>(20).isApprox(p_hole - p_bottom, 1e-5f));
  const double peg_yaw = YawOf(env_.scene().X_WO("peg"));
  const double hole_yaw = YawOf(task().X_WH(env_.scene()));
  const double gripper_yaw = env_.scene().robot().yaw();
  EXPECT_NEAR(s[23], std::sin(4 * peg_yaw), 1e-5);
  EXPECT_NEAR(s[24], std::cos(4 * peg_yaw), 1e-5);
  EXPECT_NEAR(s[25], std::sin(4 * hole_yaw), 1e-5);
  EXPECT_NEAR(s[26], std::cos(4 * hole_yaw), 1e-5);
  EXPECT_TRUE(s.segment<6>(23).isApprox(PegInsertion::YawFeatures(peg_yaw, hole_yaw, gripper_yaw), 1e-5f));
}

TEST(PegInsertionYawFeatures, FoldedTurnsAreTheExpertsTurns) {
  // The peg at 50 deg, the gripper at 0: the nearest finger axis is at -40 deg; the hole at -80 deg is a
  // face direction 40 deg from the peg's (at 10 deg), 130 deg the other way round.
  const Eigen::Matrix<float, 6, 1> f = PegInsertion::YawFeatures(50 * M_PI / 180, -80 * M_PI / 180, 0.0);
  EXPECT_NEAR(f[4], -40 * M_PI / 180, 1e-6);
  EXPECT_NEAR(f[5], -40 * M_PI / 180, 1e-6);
  for (double a : {-3.0, -0.9, -0.3, 0.0, 0.5, 2.0, 7.0}) {
    const double folded = PegInsertion::FoldQuarterTurn(a);
    EXPECT_LE(std::abs(folded), M_PI / 4 + 1e-12) << a;
    const double quarters = (a - folded) / (M_PI / 2);
    EXPECT_NEAR(quarters, std::round(quarters), 1e-9) << a;
  }
}

TEST(PegInsertionYawFeatures, EqualForTheFourEquivalentYawsOfTheSquare) {
  for (double peg : {-3.0, -1.2, -0.1, 0.4, 0.785, 2.5}) {
    for (double hole : {-2.2, 0.0, 0.7, 3.1}) {
      const double gripper = 0.3;
      const Eigen::Matrix<float, 6, 1> f = PegInsertion::YawFeatures(peg, hole, gripper);
      for (int k = -2; k <= 3; ++k) {
        for (int m : {-1, 1, 2}) {
          const Eigen::Matrix<float, 6, 1> g =
              PegInsertion::YawFeatures(peg + k * M_PI / 2, hole + m * M_PI / 2, gripper);
          EXPECT_LT((f - g).cwiseAbs().maxCoeff(), 1e-5f) << peg << " " << hole << " " << k << " " << m;
        }
      }
    }
  }
}

TEST(PegInsertionYawFeatures, ContinuousWhereTheYawCrossesAFold) {
  // The folded yaw itself jumps by a quarter turn at +-45 and +-135 deg (this is what the quaternion-only
  // state left the policy to regress); the features do not, for the peg's yaw nor for the hole's.
  const double eps = 1e-4;
  for (double fold : {M_PI / 4, -M_PI / 4, 3 * M_PI / 4, -3 * M_PI / 4}) {
    EXPECT_NEAR(std::abs(PegInsertion::FoldQuarterTurn(fold + eps) - PegInsertion::FoldQuarterTurn(fold - eps)),
                M_PI / 2, 1e-3);
    // The other yaws 0.3 / 0.2 rad away, so no difference is at a fold.
    const Eigen::Matrix<float, 6, 1> peg_below = PegInsertion::YawFeatures(fold - eps, fold + 0.3, fold - 0.2);
    const Eigen::Matrix<float, 6, 1> peg_above = PegInsertion::YawFeatures(fold + eps, fold + 0.3, fold - 0.2);
    EXPECT_LT((peg_below - peg_above).cwiseAbs().maxCoeff(), 1e-3f) << fold;
    const Eigen::Matrix<float, 6, 1> hole_below = PegInsertion::YawFeatures(fold + 0.3, fold - eps, 0.1);
    const Eigen::Matrix<float, 6, 1> hole_above = PegInsertion::YawFeatures(fold + 0.3, fold + eps, 0.1);
    EXPECT_LT((hole_below - hole_above).cwiseAbs().maxCoeff(), 1e-3f) << fold;
  }
}

ObjectConfig& Object(TaskConfig* config, const std::string& name) {
  for (ObjectConfig& o : config->objects) {
    if (o.name == name) return o;
  }
  throw std::out_of_range(name);
}

std::string ConstructionError(const std::function<void(TaskConfig*)>& edit) {
  TaskConfig config = LoadTaskConfig("peg_insertion");
  edit(&config);
  try {
    MakeTask(config);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(PegInsertion, GeometryErrorsAreConfigErrors) {
  EXPECT_THAT(ConstructionError([](TaskConfig* c) { Object(c, "hole").geometry.shape = "cylinder"; }),
              HasSubstr("object 'hole' must have shape 'box', found 'cylinder'"));
  EXPECT_THAT(ConstructionError([](TaskConfig* c) {
                Object(c, "hole").geometry.size_m = {0.035, 0.1, 0.04};
              }),
              HasSubstr("is too small for a 0.034000 m hole"));
  EXPECT_THAT(ConstructionError([](TaskConfig* c) { c->randomization.at("peg_width_m").high = {0.085}; }),
              HasSubstr("does not fit between the open fingers"));
  // The error points at the YAML.
  EXPECT_THAT(ConstructionError([](TaskConfig* c) { Object(c, "peg").geometry.shape = "sphere"; }),
              HasSubstr("peg_insertion.yaml:"));
}

TEST(PegInsertion, RangesWithoutRoomForThePegAreAConfigError) {
  TaskConfig config = LoadTaskConfig("peg_insertion");
  config.randomization.at("peg_xy_m").low = {0.0, 0.0};
  config.randomization.at("peg_xy_m").high = {0.02, 0.02};
  config.randomization.at("hole_xy_m").low = {0.0, 0.0};
  config.randomization.at("hole_xy_m").high = {0.02, 0.02};
  Env env(MakeTask(config), EnvOptions{});
  try {
    env.Reset(0);
    FAIL() << "expected a ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("peg_xy_m and hole_xy_m leave no room to place the peg"));
  }
}

// Runs the expert on `seed`; when the peg's bottom first hovers within 6 mm above the opening, aligned,
// calls `perturb` once, and after every later step `observe`. Returns whether the episode ended in
// success and whether `perturb` ran.
std::pair<bool, bool> RunPerturbed(uint64_t seed, const std::function<void(Env*)>& perturb,
                                   const std::function<void(const Env&)>& observe = nullptr) {
  EnvOptions options;
  options.stop_after_success_steps = 3;
  Env env(MakeTask(LoadTaskConfig("peg_insertion")), options);
  env.Reset(seed);
  const auto& task = dynamic_cast<const PegInsertion&>(env.task());
  std::unique_ptr<Expert> expert = task.MakeExpert();
  Rng rng(seed);
  expert->Reset(&rng);
  bool perturbed = false;
  StepResult r;
  do {
    const double above = task.PegBottom(env.scene()).z() - task.X_WH(env.scene()).translation().z();
    if (!perturbed && above > 0.0 && above < 0.006 && task.XyMisalignment(env.scene()) < 0.0015) {
      perturb(&env);
      perturbed = true;
    }
    r = env.Step(expert->Act(env.scene()));
    if (perturbed && observe) observe(env);
  } while (!r.done);
  return {r.info.success, perturbed};
}

// Guarded entry: the hole turns by 0.6 rad (and shifts 6 mm) just before the peg enters; the expert
// holds above the opening without touching the block until it has re-aligned, then inserts.
TEST(PegInsertionExpert, RealignsWhenTheHoleMovesBeforeEntry) {
  for (uint64_t seed = 0; seed < 3; ++seed) {
    int misaligned_contacts = 0, misaligned_steps = 0;
    const auto [success, perturbed] = RunPerturbed(
        seed,
        [](Env* env) {
          Eigen::Isometry3d X = env->scene().X_WO("hole") * Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitZ());
          X.translation().x() += 0.006;
          env->scene().body("hole")->setWorldTransform(ToBullet(X));
        },
        [&](const Env& env) {
          const auto& task = dynamic_cast<const PegInsertion&>(env.task());
          // Yaw difference modulo quarter turns.
          const double dyaw = YawOf(env.scene().X_WO("peg")) - YawOf(task.X_WH(env.scene()));
          const double yaw_error = std::abs(WrapAngle(4 * dyaw)) / 4;
          if (yaw_error > 0.05 || task.XyMisalignment(env.scene()) > 0.003) {
            ++misaligned_steps;
            misaligned_contacts += env.scene().InContact("peg", "hole") ? 1 : 0;
          }
        });
    EXPECT_TRUE(perturbed) << "seed " << seed;
    EXPECT_GT(misaligned_steps, 0) << "seed " << seed;
    EXPECT_EQ(misaligned_contacts, 0) << "seed " << seed;
    EXPECT_TRUE(success) << "seed " << seed;
  }
}

// Pivoting: the peg is turned by 0.25 rad about the finger axis inside the grasp just before it enters;
// once its bottom is in the hole the expert moves the grasp over the hole's axis and the walls right it.
TEST(PegInsertionExpert, InsertsAPegThatTiltedInTheGrasp) {
  for (uint64_t seed = 0; seed < 3; ++seed) {
    const auto [success, perturbed] = RunPerturbed(seed, [](Env* env) {
      const Eigen::Isometry3d X_WG = env->scene().robot().X_WG();
      const Eigen::Isometry3d turn = Eigen::Translation3d(X_WG.translation()) *
                                     Eigen::AngleAxisd(0.25, X_WG.linear().col(1)) *
                                     Eigen::Translation3d(-X_WG.translation());
      Place(&env->scene(), "peg", turn * env->scene().X_WO("peg"));
    });
    EXPECT_TRUE(perturbed) << "seed " << seed;
    EXPECT_TRUE(success) << "seed " << seed;
  }
}


// The grasp yaw is a function of the peg's yaw alone: the finger axis nearest the home yaw, whatever the
// direction of the block (an MSE-trained policy cannot regress a quarter-turn jump at that direction;
// docs/peg_insertion_findings.md). Checked when the expert first closes, on seeds whose blocks lie all
// around the peg.
TEST(PegInsertionExpert, GraspsAlongTheFingerAxisNearestTheHomeYaw) {
  for (uint64_t seed = 0; seed < 20; ++seed) {
    Env env(MakeTask(LoadTaskConfig("peg_insertion")), EnvOptions{});
    env.Reset(seed);
    const auto& task = dynamic_cast<const PegInsertion&>(env.task());
    const double home_yaw = env.scene().robot().yaw();
    const double expected = NearestSymmetricYaw(YawOf(env.scene().X_WO("peg")), M_PI / 2, home_yaw);
    std::unique_ptr<Expert> expert = task.MakeExpert();
    Rng rng(seed);
    expert->Reset(&rng);
    bool closed = false;
    for (int t = 0; t < 40 && !closed; ++t) {
      const Eigen::VectorXf action = expert->Act(env.scene());
      closed = action[4] > 0;
      if (closed) {
        EXPECT_NEAR(WrapAngle(env.scene().robot().yaw() - expected), 0.0, 0.05) << "seed " << seed;
      }
      env.Step(action);
    }
    EXPECT_TRUE(closed) << "seed " << seed;
  }
}

}  // namespace
}  // namespace difftop
