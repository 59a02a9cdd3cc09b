#include "tasks/lift_cube.h"

#include <algorithm>
#include <cmath>

#include "tasks/common.h"

namespace difftop {
namespace {

class LiftCubeExpert : public Expert {
 public:
  explicit LiftCubeExpert(const LiftCube* task) : task_(task) {}
  void Reset(Rng* /*rng*/) override {
    phase_ = Phase::kApproach;
    phase_steps_ = 0;
  }
  Eigen::VectorXf Act(const Scene& scene) override {
    const Robot& robot = scene.robot();
    const Eigen::Isometry3d X_WC = scene.X_WO("cube");
    const Eigen::Vector3d p_cube = X_WC.translation();
    const Eigen::Vector3d p_tcp = robot.X_WG().translation();
    const double yaw = NearestSymmetricYaw(YawOf(X_WC), M_PI / 2, robot.yaw());
    const double lift = task_->success_param("lift_height_m");
    ++phase_steps_;
    switch (phase_) {
      case Phase::kApproach: {
        const Eigen::Vector3d above = p_cube + Eigen::Vector3d(0, 0, 0.08);
        if ((above - p_tcp).head<2>().norm() < 0.004 && std::abs(WrapAngle(yaw - robot.yaw())) < 0.03 &&
            std::abs(above.z() - p_tcp.z()) < 0.02) {
          Next(Phase::kDescend);
        }
        return ActionTowards(robot, above, yaw, -1.0);
      }
      case Phase::kDescend: {
        if (std::abs(p_tcp.z() - p_cube.z()) < 0.004 || phase_steps_ > 20) Next(Phase::kClose);
        return ActionTowards(robot, p_cube, yaw, -1.0, 0.8);
      }
      case Phase::kClose: {
        if (phase_steps_ > 6) Next(Phase::kLift);
        return ActionTowards(robot, p_cube, yaw, 1.0, 0.5);
      }
      case Phase::kLift:
        return ActionTowards(robot, Eigen::Vector3d(p_tcp.x(), p_tcp.y(), task_->initial_height() + lift + 0.04),
                             robot.yaw(), 1.0, 0.7);
    }
    return ActionTowards(robot, p_tcp, robot.yaw(), 1.0);
  }

 private:
  enum class Phase { kApproach, kDescend, kClose, kLift };
  void Next(Phase p) {
    phase_ = p;
    phase_steps_ = 0;
  }
  const LiftCube* task_;
  Phase phase_ = Phase::kApproach;
  int phase_steps_ = 0;
};

}  // namespace

TaskSpec LiftCube::Spec() {
  TaskSpec spec;
  spec.randomization = {
      {"cube_xy_m", {-0.1, -0.1}, {0.1, 0.1}, "x, y of the cube centre, metres"},
      {"cube_yaw_rad", {-M_PI}, {M_PI}, "cube yaw, radians"},
  };
  spec.success = {{"lift_height_m", 0.1, 0.01, 0.3, "lift of the cube centre above its start, metres"}};
  spec.metrics = {"lift_height_m"};
  spec.objects = {"table", "cube"};
  return spec;
}

void LiftCube::BuildScene(Scene* scene, Rng* rng) {
  const ObjectConfig& cube = object("cube");
  const std::vector<double> xy = Sample("cube_xy_m", rng);
  const double yaw = Sample("cube_yaw_rad", rng)[0];
  z0_ = cube.geometry.shape == "box" ? 0.5 * cube.geometry.size_m[2] : cube.position_m[2];
  AddObjects(config(), {{"cube", PlanarPose(xy[0], xy[1], z0_, yaw)}}, scene);
}

bool LiftCube::Success(const Scene& scene) const {
  const double h = scene.X_WO("cube").translation().z() - z0_;
  return h >= success_param("lift_height_m") && scene.RobotTouches("cube");
}

double LiftCube::DenseReward(const Scene& scene) const {
  if (Success(scene)) return 1.0;
  const Eigen::Vector3d p_cube = scene.X_WO("cube").translation();
  const double reach = ReachReward((p_cube - scene.robot().X_WG().translation()).norm());
  const double grasp = Grasped(scene, "cube") ? 1.0 : 0.0;
  const double lift = grasp * std::clamp((p_cube.z() - z0_) / success_param("lift_height_m"), 0.0, 1.0);
  return 0.25 * reach + 0.25 * grasp + 0.5 * lift;
}

std::map<std::string, double> LiftCube::Metrics(const Scene& scene) const {
  return {{"lift_height_m", scene.X_WO("cube").translation().z() - z0_}};
}

Eigen::VectorXf LiftCube::PrivilegedState(const Scene& scene) const {
  const Eigen::Isometry3d X = scene.X_WO("cube");
  Eigen::Quaterniond q(X.linear());
  if (q.w() < 0) q.coeffs() = -q.coeffs();  // one sign per orientation
  const Eigen::Vector3d rel = X.translation() - scene.robot().X_WG().translation();
  Eigen::VectorXf s(10);
  s << X.translation().cast<float>(), static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z()),
      static_cast<float>(q.w()), rel.cast<float>();
  return s;
}

std::unique_ptr<Expert> LiftCube::MakeExpert() const { return std::make_unique<LiftCubeExpert>(this); }

}  // namespace difftop
