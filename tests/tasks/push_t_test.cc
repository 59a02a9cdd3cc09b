// push_t: coverage against hand-computed overlaps, the success predicate and metrics on hand-placed
// states, the reset distribution, config validation and the expert's modes.
#include "tasks/push_t.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "core/errors.h"
#include "envs/env.h"
#include "tasks/common.h"
#include "tasks/demos.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;

// The shipped T's dimensions, read from its YAML: bar bx x by, stem sx x sy, and a = y of the bar/stem
// junction in the block frame (the centroid is the origin).
struct TDims {
  double bx, by, sx, sy, a;
  double area() const { return bx * by + sx * sy; }
};

TDims Dims(const TaskConfig& c) {
  const ObjectConfig* block = c.FindObject("block");
  const ShapePart& bar = block->geometry.parts.at(0);
  const ShapePart& stem = block->geometry.parts.at(1);
  return {bar.size_m[0], bar.size_m[1], stem.size_m[0], stem.size_m[1],
          bar.position_m[1] - 0.5 * bar.size_m[1]};
}

TaskConfig Config(double target_yaw_rad = M_PI / 4) {
  TaskConfig c = LoadTaskConfig("push_t");
  c.success["target_yaw_rad"] = target_yaw_rad;
  return c;
}

// A scene with the block placed by hand at X_WB (and the goal at the target), the pusher at p_WP.
std::unique_ptr<Scene> PlacedScene(const PushT& task, const Eigen::Isometry3d& X_WB,
                                   const Eigen::Vector2d& p_WP = Eigen::Vector2d(0.3, -0.3)) {
  auto scene = std::make_unique<Scene>(task.config());
  Eigen::Isometry3d X_WGoal = task.X_WTarget();
  X_WGoal.translation().z() = 0.0005;
  AddObjects(task.config(), {{"block", X_WB}, {"goal", X_WGoal}}, scene.get());
  scene->robot().ResetPose(Eigen::Vector3d(p_WP.x(), p_WP.y(), 0.004), 0.0);
  return scene;
}

TEST(PushT, FootprintIsTheTUnion) {
  const TaskConfig c = Config();
  const PushT task(c);
  const TDims d = Dims(c);
  EXPECT_EQ(task.footprint_B().size(), 8u);
  EXPECT_NEAR(task.footprint_area_m2(), d.area(), 1e-12);
  EXPECT_NEAR(d.area(), 0.0175, 1e-12);  // t_block.obj doubled
  // The T rests on the table: centroid at half its height.
  EXPECT_NEAR(task.rest_height_m(), 0.015, 1e-12);
  // Bar edges: the top, both ends and both undersides (5); stem edges: both sides and the bottom (3).
  const std::vector<int>& parts = task.edge_part();
  EXPECT_EQ(std::count(parts.begin(), parts.end(), 0), 5);
  EXPECT_EQ(std::count(parts.begin(), parts.end(), 1), 3);
}

TEST(PushT, CoverageMatchesHandComputedOverlaps) {
  // Target yaw 0, so the block frame's x axis is the world's.
  const TaskConfig c = Config(0.0);
  const PushT task(c);
  const TDims d = Dims(c);
  const Eigen::Isometry3d X_WT = task.X_WTarget();
  EXPECT_NEAR(task.Coverage(X_WT), 1.0, 1e-12);
  // Translated by t along x (t below the stem's half width): each part loses t times its y extent.
  for (double t : {0.001, 0.004375, 0.01, 0.02}) {
    const double expected = 1.0 - t * (d.by + d.sy) / d.area();
    EXPECT_NEAR(task.Coverage(PlanarPose(t, 0.0, 0.015, 0.0)), expected, 1e-12) << t;
    EXPECT_NEAR(task.Coverage(PlanarPose(-t, 0.0, 0.015, 0.0)), expected, 1e-12) << -t;
  }
  // Translated by t along +y (t below the bar's height): the bar loses bx * t; the stem loses sx * t
  // at its bottom but its top moves into the bar's old place, so only the T's width counts.
  EXPECT_NEAR(task.Coverage(PlanarPose(0.0, 0.01, 0.015, 0.0)), 1.0 - 0.01 * d.bx / d.area(), 1e-12);
  // Disjoint.
  EXPECT_EQ(task.Coverage(PlanarPose(0.5, 0.0, 0.015, 0.0)), 0.0);
  EXPECT_EQ(task.Coverage(PlanarPose(0.0, -0.3, 0.015, 0.0)), 0.0);
  // Upside down (yaw pi about the centroid): bar x stem' and stem x bar' overlap in sx x by squares,
  // stem x stem' over y in [-a, a]; bar x bar' is empty.
  const double flipped = (2.0 * d.sx * d.by + 2.0 * d.sx * d.a) / d.area();
  EXPECT_NEAR(task.Coverage(PlanarPose(0.0, 0.0, 0.015, M_PI)), flipped, 1e-12);
  EXPECT_NEAR(flipped, 0.387755102, 1e-8);
  // Only the planar pose matters (height is ignored).
  EXPECT_NEAR(task.Coverage(PlanarPose(0.01, 0.0, 0.2, 0.0)),
              task.Coverage(PlanarPose(0.01, 0.0, 0.015, 0.0)), 1e-15);
}

// An independent overlap: the T's two parts have disjoint interiors, so the overlap of two Ts is the sum
// of the four part-by-part overlaps of convex rectangles (Sutherland-Hodgman clipping).
using Ring = std::vector<Eigen::Vector2d>;

Ring Clip(const Ring& subject, const Ring& convex_ccw) {
  Ring out = subject;
  for (std::size_t i = 0; i < convex_ccw.size() && !out.empty(); ++i) {
    const Eigen::Vector2d a = convex_ccw[i], b = convex_ccw[(i + 1) % convex_ccw.size()];
    auto side = [&](const Eigen::Vector2d& p) {
      return (b - a).x() * (p - a).y() - (b - a).y() * (p - a).x();
    };
    Ring in = std::move(out);
    out.clear();
    for (std::size_t j = 0; j < in.size(); ++j) {
      const Eigen::Vector2d p = in[j], q = in[(j + 1) % in.size()];
      const double sp = side(p), sq = side(q);
      if (sp >= 0) out.push_back(p);
      if ((sp >= 0) != (sq >= 0)) out.push_back(p + (q - p) * (sp / (sp - sq)));
    }
  }
  return out;
}

double Area(const Ring& r) {
  double s = 0.0;
  for (std::size_t i = 0; i < r.size(); ++i) {
    const Eigen::Vector2d& a = r[i];
    const Eigen::Vector2d& b = r[(i + 1) % r.size()];
    s += a.x() * b.y() - a.y() * b.x();
  }
  return 0.5 * std::abs(s);
}

std::vector<Ring> Parts(const TDims& d, double x, double y, double yaw) {
  const double bar_y = d.a + 0.5 * d.by, stem_y = d.a - 0.5 * d.sy;
  std::vector<Ring> parts;
  for (const auto& [cx, cy, hx, hy] : {std::array<double, 4>{0.0, bar_y, 0.5 * d.bx, 0.5 * d.by},
                                       std::array<double, 4>{0.0, stem_y, 0.5 * d.sx, 0.5 * d.sy}}) {
    Ring r;
    for (const auto& [u, v] :
         {std::pair{-hx, -hy}, std::pair{hx, -hy}, std::pair{hx, hy}, std::pair{-hx, hy}}) {
      const double px = cx + u, py = cy + v;
      r.emplace_back(x + std::cos(yaw) * px - std::sin(yaw) * py,
                     y + std::sin(yaw) * px + std::cos(yaw) * py);
    }
    parts.push_back(r);
  }
  return parts;
}

TEST(PushT, CoverageAgreesWithPartByPartClippingOnRandomPoses) {
  const TaskConfig c = Config();
  const PushT task(c);
  const TDims d = Dims(c);
  const Eigen::Isometry3d X_WT = task.X_WTarget();
  const std::vector<Ring> target = Parts(d, X_WT.translation().x(), X_WT.translation().y(), YawOf(X_WT));
  Rng rng(5);
  for (int i = 0; i < 300; ++i) {
    // Mostly near the target (partial overlaps, nearly coincident edges), some exactly aligned turns.
    const double s = i < 100 ? 0.2 : (i < 200 ? 0.02 : 1e-6);
    const double x = rng.Uniform(-s, s), y = rng.Uniform(-s, s);
    const double yaw = M_PI / 4 + (i % 10 == 0 ? (i % 4) * M_PI / 2 : rng.Uniform(-M_PI, M_PI) * s / 0.2);
    double overlap = 0.0;
    for (const Ring& p : Parts(d, x, y, yaw)) {
      for (const Ring& q : target) overlap += Area(Clip(p, q));
    }
    EXPECT_NEAR(task.Coverage(PlanarPose(x, y, 0.015, yaw)), overlap / d.area(), 1e-9)
        << x << " " << y << " " << yaw;
  }
}

TEST(PushT, CoverageFollowsTheTargetPose) {
  const TaskConfig c = Config();  // yaw pi / 4
  const PushT task(c);
  const TDims d = Dims(c);
  const Eigen::Isometry3d X_WT = task.X_WTarget();
  EXPECT_NEAR(YawOf(X_WT), M_PI / 4, 1e-12);
  EXPECT_NEAR(task.Coverage(X_WT), 1.0, 1e-12);
  // A shift along the target's own x axis costs what a shift along x costs an unrotated T.
  EXPECT_NEAR(task.Coverage(X_WT * PlanarPose(0.01, 0.0, 0.0, 0.0)), 1.0 - 0.01 * (d.by + d.sy) / d.area(),
              1e-12);
  // A full turn is no change; the T has no rotational symmetry, so a half turn is the flipped overlap.
  EXPECT_NEAR(task.Coverage(X_WT * PlanarPose(0.0, 0.0, 0.0, 2.0 * M_PI)), 1.0, 1e-12);
  EXPECT_NEAR(task.Coverage(X_WT * PlanarPose(0.0, 0.0, 0.0, M_PI)), 0.387755102, 1e-8);
}

TEST(PushT, SuccessAndMetricsOnHandPlacedStates) {
  const TaskConfig c = Config();
  const PushT task(c);
  const Eigen::Isometry3d X_WT = task.X_WTarget();
  {
    const auto scene = PlacedScene(task, X_WT);
    EXPECT_TRUE(task.Success(*scene));
    const auto m = task.Metrics(*scene);
    EXPECT_NEAR(m.at("coverage"), 1.0, 1e-12);
    EXPECT_NEAR(m.at("position_error_m"), 0.0, 1e-12);
    EXPECT_NEAR(m.at("yaw_error_rad"), 0.0, 1e-12);
    std::string why;
    EXPECT_FALSE(task.Failed(*scene, &why));
  }
  // 0.95 coverage is a shift of 0.004375 m along the T's x axis: 4 mm passes, 5 mm does not.
  {
    const auto scene = PlacedScene(task, X_WT * PlanarPose(0.004, 0.0, 0.0, 0.0));
    EXPECT_TRUE(task.Success(*scene));
    const auto m = task.Metrics(*scene);
    EXPECT_NEAR(m.at("coverage"), 1.0 - 0.004 * 0.2 / 0.0175, 1e-12);
    EXPECT_NEAR(m.at("position_error_m"), 0.004, 1e-12);
  }
  {
    const auto scene = PlacedScene(task, X_WT * PlanarPose(0.005, 0.0, 0.0, 0.0));
    EXPECT_FALSE(task.Success(*scene));
  }
  // A rotation in place: the yaw error is reported, wrapped.
  {
    const auto scene = PlacedScene(task, X_WT * PlanarPose(0.0, 0.0, 0.0, -0.03));
    const auto m = task.Metrics(*scene);
    EXPECT_NEAR(m.at("yaw_error_rad"), 0.03, 1e-9);
    EXPECT_GT(m.at("coverage"), 0.9);
    EXPECT_LT(m.at("coverage"), 1.0);
  }
  // The threshold is the config's.
  TaskConfig strict = Config();
  strict.success["coverage"] = 0.99;
  const PushT strict_task(strict);
  EXPECT_FALSE(strict_task.Success(*PlacedScene(strict_task, X_WT * PlanarPose(0.004, 0.0, 0.0, 0.0))));
}

TEST(PushT, PrivilegedStateLayout) {
  const TaskConfig c = Config();
  const PushT task(c);
  const Eigen::Isometry3d X_WB = PlanarPose(0.1, -0.05, 0.015, 0.5);
  const auto scene = PlacedScene(task, X_WB, Eigen::Vector2d(0.1, 0.15));
  const Eigen::VectorXf s = task.PrivilegedState(*scene);
  ASSERT_EQ(s.size(), 9);
  EXPECT_FLOAT_EQ(s[0], 0.1f);
  EXPECT_FLOAT_EQ(s[1], -0.05f);
  EXPECT_FLOAT_EQ(s[2], static_cast<float>(std::sin(0.5)));
  EXPECT_FLOAT_EQ(s[3], static_cast<float>(std::cos(0.5)));
  EXPECT_FLOAT_EQ(s[4], 0.1f);  // the target is at the origin
  EXPECT_FLOAT_EQ(s[5], -0.05f);
  EXPECT_FLOAT_EQ(s[6], static_cast<float>(0.5 - M_PI / 4));
  // The pusher 0.2 m along world +y from the block: in the block frame, rotated by -0.5.
  EXPECT_NEAR(s[7], 0.2 * std::sin(0.5), 1e-6);
  EXPECT_NEAR(s[8], 0.2 * std::cos(0.5), 1e-6);
}

TEST(PushT, FailsWhenTheBlockTipsOver) {
  const TaskConfig c = Config();
  const PushT task(c);
  Eigen::Isometry3d X = PlanarPose(0.0, 0.1, 0.05, 0.0);
  X.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  std::string why;
  EXPECT_TRUE(task.Failed(*PlacedScene(task, X), &why));
  EXPECT_THAT(why, HasSubstr("tipped over"));
}

TEST(PushT, ResetsAwayFromTheTargetWithThePusherClear) {
  const TaskConfig c = Config();
  Env env(MakeTask(c), EnvOptions{});
  const auto& task = dynamic_cast<const PushT&>(env.task());
  const Eigen::Vector3d p_WT = task.X_WTarget().translation();
  std::set<double> xs;
  for (uint64_t seed = 0; seed < 40; ++seed) {
    env.Reset(seed);
    const Eigen::Isometry3d X_WB = env.scene().X_WO("block");
    const double offset = (X_WB.translation() - p_WT).head<2>().norm();
    EXPECT_GE(offset, 0.08 - 1e-4) << seed;
    EXPECT_LE(offset, 0.15 + 1e-4) << seed;
    EXPECT_NEAR(X_WB.translation().z(), 0.015, 1e-3) << seed;
    EXPECT_LT(task.Coverage(X_WB), 0.5) << seed;  // every episode needs real pushing
    EXPECT_FALSE(env.scene().RobotTouches("block")) << seed;
    const Eigen::Vector3d p_WP = env.scene().robot().X_WG().translation();
    EXPECT_NEAR(p_WP.z(), 0.004, 1e-3) << seed;
    xs.insert(p_WP.x());
  }
  EXPECT_EQ(xs.size(), 40u);  // the pusher's start is randomized
}

TEST(PushT, RejectsBadGeometry) {
  {
    TaskConfig c = Config();
    for (ObjectConfig& o : c.objects) {
      if (o.name == "goal") o.geometry.parts[1].size_m[0] = 0.04;  // a thinner stem
    }
    try {
      PushT task(c);
      FAIL() << "expected a ConfigError";
    } catch (const ConfigError& e) {
      EXPECT_THAT(e.what(), HasSubstr("push_t.yaml:"));
      EXPECT_THAT(e.what(), HasSubstr("the goal's footprint must equal the block's"));
    }
  }
  {
    TaskConfig c = Config();
    for (ObjectConfig& o : c.objects) {
      if (o.name == "block") o.geometry.parts[0].shape = "cylinder";
    }
    try {
      PushT task(c);
      FAIL() << "expected a ConfigError";
    } catch (const ConfigError& e) {
      EXPECT_THAT(e.what(), HasSubstr("part 0 of object 'block' must be a box"));
    }
  }
  {
    TaskConfig c = Config();
    for (ObjectConfig& o : c.objects) {
      if (o.name == "block") o.geometry.parts[1].position_m[1] = -0.3;  // the stem no longer touches the bar
    }
    try {
      PushT task(c);
      FAIL() << "expected a ConfigError";
    } catch (const ConfigError& e) {
      EXPECT_THAT(e.what(), HasSubstr("one connected footprint"));
    }
  }
  {
    TaskConfig c = Config();
    for (ObjectConfig& o : c.objects) {
      if (o.name == "block") o.geometry.parts[1].position_m[1] = -0.05;  // overlaps: centroid moves
    }
    try {
      PushT task(c);
      FAIL() << "expected a ConfigError";
    } catch (const ConfigError& e) {
      EXPECT_THAT(e.what(), HasSubstr("centroid at the object origin"));
    }
  }
}

TEST(PushT, ExpertDrawsSeveralModes) {
  const TaskConfig c = Config();
  const PushT task(c);
  std::set<std::string> modes;
  for (uint64_t seed = 0; seed < 20; ++seed) {
    std::unique_ptr<Expert> expert = task.MakeExpert();
    Rng rng(EpisodeSeed(c.name, "expert", seed));
    expert->Reset(&rng);
    modes.insert(expert->mode());
  }
  EXPECT_GE(modes.size(), 2u);
  EXPECT_EQ(modes, (std::set<std::string>{"bar_left", "bar_right", "stem"}));
}

// On one episode seed, two modes give different demonstrations that both succeed.
TEST(PushT, ModesAreDistinctStrategiesThatBothSucceed) {
  const TaskConfig c = Config();
  EnvOptions options;
  options.stop_after_success_steps = 3;
  Env env(MakeTask(c), options);
  auto rollout = [&](const std::string& mode, std::vector<Eigen::VectorXf>* actions) {
    env.Reset(2);
    std::unique_ptr<Expert> expert = env.task().MakeExpert();
    for (uint64_t s = 0;; ++s) {
      Rng rng(s);
      expert->Reset(&rng);
      if (expert->mode() == mode) break;
    }
    while (true) {
      const Eigen::VectorXf a = expert->Act(env.scene());
      actions->push_back(a);
      const StepResult r = env.Step(a);
      if (r.done) return r.info.success;
    }
  };
  std::vector<Eigen::VectorXf> left, stem;
  EXPECT_TRUE(rollout("bar_left", &left));
  EXPECT_TRUE(rollout("stem", &stem));
  std::size_t t = 0;
  while (t < std::min(left.size(), stem.size()) && left[t].isApprox(stem[t])) ++t;
  EXPECT_LT(t, std::min(left.size(), stem.size()));  // they part ways
}

// With absolute position actions (robot.position_actions: absolute, Diffusion Policy's Push-T action
// space) the expert sends the position its step reaches: it still succeeds, each action is within one
// max_delta_pos_m step of the pusher, and once finished it holds the pusher still (not the zero action,
// which would drive the pusher to the workspace centre).
TEST(PushT, ExpertSucceedsWithAbsolutePositionActions) {
  TaskConfig c = Config();
  c.robot.position_actions = "absolute";
  c.end_on_success_steps = 0;
  const RobotConfig& rc = c.robot;
  Env env(MakeTask(c), EnvOptions{});
  for (uint64_t seed = 0; seed < 3; ++seed) {
    env.Reset(seed);
    std::unique_ptr<Expert> expert = env.task().MakeExpert();
    Rng rng(seed);
    expert->Reset(&rng);
    StepResult r;
    double worst_step = 0.0;
    std::vector<Eigen::Vector2d> positions;
    do {
      const Eigen::Vector2d p = env.scene().robot().X_WG().translation().head<2>();
      positions.push_back(p);
      const Eigen::VectorXf a = expert->Act(env.scene());
      ASSERT_EQ(a.size(), 2);
      const Eigen::Vector2d goal(rc.PositionOfAction(0, a[0]), rc.PositionOfAction(1, a[1]));
      worst_step = std::max(worst_step, (goal - p).cwiseAbs().maxCoeff());
      r = env.Step(a);
    } while (!r.done);
    EXPECT_TRUE(r.info.success) << "seed " << seed;
    EXPECT_EQ(r.info.end_reason, "horizon") << "seed " << seed;
    EXPECT_LE(worst_step, rc.max_delta_pos_m + 1e-6) << "seed " << seed;
    // It finished before the horizon and held the pusher still (the zero action would have driven it to
    // the workspace centre, under the block at the target).
    const Eigen::Vector2d p_end = env.scene().robot().X_WG().translation().head<2>();
    EXPECT_NEAR((positions[positions.size() - 10] - p_end).norm(), 0.0, 1e-3) << "seed " << seed;
  }
}

TEST(PushT, TheEpisodeEndsWhenCoverageReachesTheThreshold) {
  // end_on_success_steps: 1 in push_t.yaml (Diffusion Policy's Push-T): with no stop requested by the
  // evaluation, the expert's episode ends at the first step of success, so success at the end is success
  // once. With the key at 0 the same episode runs on to the horizon.
  for (const int end_steps : {1, 0}) {
    TaskConfig c = Config();
    ASSERT_EQ(c.end_on_success_steps, 1);
    c.end_on_success_steps = end_steps;
    Env env(MakeTask(c), EnvOptions{});
    env.Reset(2);
    std::unique_ptr<Expert> expert = env.task().MakeExpert();
    Rng rng(0);
    expert->Reset(&rng);
    StepResult r;
    int first_success = -1;
    do {
      r = env.Step(expert->Act(env.scene()));
      if (r.info.success && first_success < 0) first_success = r.info.step;
    } while (!r.done);
    ASSERT_GT(first_success, 0);
    if (end_steps == 1) {
      EXPECT_EQ(r.info.end_reason, "success");
      EXPECT_EQ(r.info.step, first_success);
      EXPECT_TRUE(r.info.success);
      EXPECT_GE(r.info.metrics.at("coverage"), c.success.at("coverage"));
    } else {
      EXPECT_EQ(r.info.end_reason, "horizon");
      EXPECT_EQ(r.info.step, c.horizon_steps);
    }
  }
}

}  // namespace
}  // namespace difftop
