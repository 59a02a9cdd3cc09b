#include "tasks/stack_cube.h"

#include <algorithm>
#include <cmath>

#include "core/errors.h"
#include "tasks/common.h"

namespace difftop {
namespace {

constexpr double kQuarterTurn = M_PI / 2;
constexpr double kSeparationMarginM = 0.03;  // between the footprints' circumscribed circles
constexpr int kPlacementTries = 1000;

Eigen::Vector4f Quaternion(const Eigen::Isometry3d& X) {
  Eigen::Quaterniond q(X.linear());
  if (q.w() < 0) q.coeffs() = -q.coeffs();  // one sign per orientation
  return q.coeffs().cast<float>();          // (x, y, z, w)
}

class StackCubeExpert : public Expert {
 public:
  explicit StackCubeExpert(const StackCube* task) : task_(task) {}
  void Reset(Rng* /*rng*/) override {
    phase_ = Phase::kApproach;
    phase_steps_ = 0;
    grasp_yaw_set_ = false;
  }
  Eigen::VectorXf Act(const Scene& scene) override {
    const Robot& robot = scene.robot();
    const Eigen::Isometry3d X_WC = scene.X_WO("cube");
    const Eigen::Isometry3d X_WB = scene.X_WO("base");
    const Eigen::Vector3d p_cube = X_WC.translation();
    const Eigen::Vector3d p_base = X_WB.translation();
    const Eigen::Vector3d p_tcp = robot.X_WG().translation();
    const double base_top = p_base.z() + task_->base_half_height();
    // TCP height that puts the cube's bottom `gap` above the base's top, keeping the grasp offset.
    const auto tcp_z_for_gap = [&](double gap) {
      return base_top + gap + task_->cube_half_height() + (p_tcp.z() - p_cube.z());
    };
    ++phase_steps_;
    switch (phase_) {
      case Phase::kApproach: {
        if (!grasp_yaw_set_) {
          grasp_yaw_ = GraspYaw(YawOf(X_WC), robot.yaw(), (p_base - p_cube).head<2>());
          grasp_yaw_set_ = true;
        }
        const double yaw = NearestSymmetricYaw(YawOf(X_WC), kQuarterTurn, grasp_yaw_);
        const Eigen::Vector3d above = p_cube + Eigen::Vector3d(0, 0, 0.08);
        if ((above - p_tcp).head<2>().norm() < 0.004 && std::abs(WrapAngle(yaw - robot.yaw())) < 0.03 &&
            std::abs(above.z() - p_tcp.z()) < 0.02) {
          Next(Phase::kDescend);
        }
        return ActionTowards(robot, above, yaw, -1.0);
      }
      case Phase::kDescend: {
        const double yaw = NearestSymmetricYaw(YawOf(X_WC), kQuarterTurn, grasp_yaw_);
        if (std::abs(p_tcp.z() - p_cube.z()) < 0.004 || phase_steps_ > 20) Next(Phase::kClose);
        return ActionTowards(robot, p_cube, yaw, -1.0, 0.8);
      }
      case Phase::kClose: {
        if (phase_steps_ > 5) Next(Phase::kLift);
        return ActionTowards(robot, p_cube, robot.yaw(), 1.0, 0.5);
      }
      case Phase::kLift: {
        const double z = tcp_z_for_gap(0.04);
        if (p_tcp.z() > z - 0.01) Next(Phase::kCarry);
        return ActionTowards(robot, Eigen::Vector3d(p_tcp.x(), p_tcp.y(), z), robot.yaw(), 1.0, 0.8);
      }
      case Phase::kCarry: {
        const Eigen::Vector2d error = (p_base - p_cube).head<2>();
        const double yaw_error = AlignmentYawError(X_WC, X_WB);
        const double z = tcp_z_for_gap(0.04);
        if (error.norm() < 0.003 && std::abs(yaw_error) < 0.04 && std::abs(p_tcp.z() - z) < 0.01) {
          Next(Phase::kPlace);
        }
        const Eigen::Vector3d target(p_tcp.x() + error.x(), p_tcp.y() + error.y(), z);
        return ActionTowards(robot, target, robot.yaw() + yaw_error, 1.0);
      }
      case Phase::kPlace: {
        const Eigen::Vector2d error = (p_base - p_cube).head<2>();
        const double gap = p_cube.z() - task_->cube_half_height() - base_top;
        // Resting (within 3 mm, or no longer sinking because it sits on the base), or out of budget.
        const bool stalled = phase_steps_ > 3 && last_z_ - p_cube.z() < 0.0005;
        last_z_ = p_cube.z();
        if (gap < 0.003 || stalled || phase_steps_ > 15) Next(Phase::kRelease);
        const Eigen::Vector3d target(p_tcp.x() + error.x(), p_tcp.y() + error.y(), tcp_z_for_gap(0.001));
        return ActionTowards(robot, target, robot.yaw(), 1.0, 0.6);
      }
      case Phase::kRelease: {
        if (phase_steps_ > 2) Next(Phase::kRetreat);
        return ActionTowards(robot, p_tcp, robot.yaw(), -1.0, 0.0);
      }
      case Phase::kRetreat:
        return ActionTowards(robot, Eigen::Vector3d(p_tcp.x(), p_tcp.y(), base_top + 0.12), robot.yaw(), -1.0,
                             0.5);
    }
    return ActionTowards(robot, p_tcp, robot.yaw(), -1.0);
  }

 private:
  enum class Phase { kApproach, kDescend, kClose, kLift, kCarry, kPlace, kRelease, kRetreat };
  void Next(Phase p) {
    phase_ = p;
    phase_steps_ = 0;
  }
  // Of the two finger axes a square cube offers, prefer the one more perpendicular to the direction
  // from the cube to the base (so an open finger does not sweep into the base); returns a yaw near the
  // current one with that finger axis. The fingers close along the TCP's y axis.
  static double GraspYaw(double cube_yaw, double current_yaw, const Eigen::Vector2d& to_base) {
    const double a = NearestSymmetricYaw(cube_yaw, kQuarterTurn, current_yaw);
    const double b = a + (WrapAngle(current_yaw - a) >= 0 ? kQuarterTurn : -kQuarterTurn);
    const Eigen::Vector2d dir =
        to_base.norm() > 1e-9 ? Eigen::Vector2d(to_base.normalized()) : Eigen::Vector2d::UnitX();
    const auto finger_alignment = [&](double yaw) {
      return std::abs(-std::sin(yaw) * dir.x() + std::cos(yaw) * dir.y());
    };
    return finger_alignment(b) + 0.2 < finger_alignment(a) ? b : a;
  }
  // The yaw change that turns the held cube's faces parallel to the base's (quarter-turn symmetry).
  static double AlignmentYawError(const Eigen::Isometry3d& X_WC, const Eigen::Isometry3d& X_WB) {
    const double cube_yaw = YawOf(X_WC);
    return NearestSymmetricYaw(YawOf(X_WB), kQuarterTurn, cube_yaw) - cube_yaw;
  }

  const StackCube* task_;
  Phase phase_ = Phase::kApproach;
  int phase_steps_ = 0;
  double grasp_yaw_ = 0.0;
  bool grasp_yaw_set_ = false;
  double last_z_ = 0.0;
};

}  // namespace

TaskSpec StackCube::Spec() {
  TaskSpec spec;
  spec.randomization = {
      {"cube_xy_m", {-0.12, -0.12}, {0.12, 0.12}, "x, y of the picked cube's centre, metres"},
      {"cube_yaw_rad", {-M_PI}, {M_PI}, "picked cube's yaw, radians"},
      {"base_xy_m", {-0.12, -0.12}, {0.12, 0.12}, "x, y of the base cube's centre, metres"},
      {"base_yaw_rad", {-M_PI}, {M_PI}, "base cube's yaw, radians"},
  };
  spec.success = {
      {"height_tolerance_m", 0.005, 0.0005, 0.05, "|cube bottom - base top| at most this, metres"},
      {"xy_tolerance_m", 0.02, 0.001, 0.1, "horizontal distance of the two centres at most this, metres"},
      {"rest_speed_mps", 0.05, 0.001, 1.0, "the cube's linear speed at most this, metres per second"},
  };
  spec.metrics = {"xy_offset_m", "height_error_m"};
  spec.objects = {"table", "cube", "base"};
  return spec;
}

double StackCube::cube_half_height() const { return ShapeHalfExtents(object("cube").geometry).z(); }

double StackCube::base_half_height() const { return ShapeHalfExtents(object("base").geometry).z(); }

double StackCube::min_separation_m() const {
  const btVector3 c = ShapeHalfExtents(object("cube").geometry);
  const btVector3 b = ShapeHalfExtents(object("base").geometry);
  return std::hypot(c.x(), c.y()) + std::hypot(b.x(), b.y()) + kSeparationMarginM;
}

void StackCube::BuildScene(Scene* scene, Rng* rng) {
  const std::vector<double> base_xy = Sample("base_xy_m", rng);
  const double base_yaw = Sample("base_yaw_rad", rng)[0];
  std::vector<double> cube_xy;
  bool placed = false;
  for (int i = 0; i < kPlacementTries && !placed; ++i) {
    cube_xy = Sample("cube_xy_m", rng);
    placed = std::hypot(cube_xy[0] - base_xy[0], cube_xy[1] - base_xy[1]) >= min_separation_m();
  }
  if (!placed) {
    SourceLocation where = range("cube_xy_m").where;
    if (where.file.empty()) where.file = config().source_file;
    throw ConfigError(
        where, "randomization ranges cube_xy_m and base_xy_m leave no room to place the cubes " +
                   std::to_string(min_separation_m()) + " m apart (tried " + std::to_string(kPlacementTries) +
                   " positions)");
  }
  const double cube_yaw = Sample("cube_yaw_rad", rng)[0];
  AddObjects(config(),
             {{"base", PlanarPose(base_xy[0], base_xy[1], base_half_height(), base_yaw)},
              {"cube", PlanarPose(cube_xy[0], cube_xy[1], cube_half_height(), cube_yaw)}},
             scene);
}

double StackCube::HeightError(const Scene& scene) const {
  const double bottom = scene.X_WO("cube").translation().z() - cube_half_height();
  const double top = scene.X_WO("base").translation().z() + base_half_height();
  return bottom - top;
}

double StackCube::XyOffset(const Scene& scene) const {
  return (scene.X_WO("cube").translation() - scene.X_WO("base").translation()).head<2>().norm();
}

bool StackCube::Success(const Scene& scene) const {
  const double speed = scene.body("cube")->getLinearVelocity().length();
  return std::abs(HeightError(scene)) <= success_param("height_tolerance_m") &&
         XyOffset(scene) <= success_param("xy_tolerance_m") && speed <= success_param("rest_speed_mps") &&
         !scene.RobotTouches("cube");
}

double StackCube::DenseReward(const Scene& scene) const {
  if (Success(scene)) return 1.0;
  const double speed = scene.body("cube")->getLinearVelocity().length();
  const bool released = !scene.RobotTouches("cube");
  if (std::abs(HeightError(scene)) <= success_param("height_tolerance_m") &&
      XyOffset(scene) <= success_param("xy_tolerance_m")) {
    return 0.8 + 0.1 * (released ? 1.0 : 0.0) + 0.1 * (1.0 - std::tanh(10.0 * speed));
  }
  const Eigen::Vector3d p_cube = scene.X_WO("cube").translation();
  const Eigen::Vector3d p_goal =
      scene.X_WO("base").translation() + Eigen::Vector3d(0, 0, base_half_height() + cube_half_height());
  const double reach = ReachReward((p_cube - scene.robot().X_WG().translation()).norm());
  const double grasp = Grasped(scene, "cube") ? 1.0 : 0.0;
  return 0.2 * reach + 0.2 * grasp + 0.4 * grasp * ReachReward((p_cube - p_goal).norm());
}

std::map<std::string, double> StackCube::Metrics(const Scene& scene) const {
  return {{"xy_offset_m", XyOffset(scene)}, {"height_error_m", HeightError(scene)}};
}

Eigen::VectorXf StackCube::PrivilegedState(const Scene& scene) const {
  const Eigen::Isometry3d X_WC = scene.X_WO("cube");
  const Eigen::Isometry3d X_WB = scene.X_WO("base");
  const Eigen::Vector3d p_GC = X_WC.translation() - scene.robot().X_WG().translation();
  const Eigen::Vector3d p_CB = X_WB.translation() - X_WC.translation();
  Eigen::VectorXf s(20);
  s << X_WC.translation().cast<float>(), Quaternion(X_WC), X_WB.translation().cast<float>(), Quaternion(X_WB),
      p_GC.cast<float>(), p_CB.cast<float>();
  return s;
}

std::unique_ptr<Expert> StackCube::MakeExpert() const { return std::make_unique<StackCubeExpert>(this); }

}  // namespace difftop
