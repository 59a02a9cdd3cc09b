#include "tasks/open_drawer.h"

#include <algorithm>
#include <cmath>

#include "tasks/common.h"

namespace difftop {
namespace {

Eigen::Isometry3d NominalPose(const ObjectConfig& o) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(o.position_m[0], o.position_m[1], o.position_m[2]);
  X.linear() = (Eigen::AngleAxisd(o.rpy_rad[2], Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(o.rpy_rad[1], Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(o.rpy_rad[0], Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  return X;
}

Eigen::Matrix3d PartRotation(const ShapePart& part) {
  return (Eigen::AngleAxisd(part.rpy_rad[2], Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(part.rpy_rad[1], Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(part.rpy_rad[0], Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

// Finger clearance on each side of the grip when the expert descends around it, metres.
constexpr double kGraspClearanceM = 0.015;
// The expert pulls this far (as a fraction of the range) beyond the success threshold, staying short of
// the upper limit.
constexpr double kPullMarginFraction = 0.05;

class OpenDrawerExpert : public Expert {
 public:
  explicit OpenDrawerExpert(const OpenDrawer* task) : task_(task) {}
  void Reset(Rng* /*rng*/) override {
    phase_ = Phase::kApproach;
    phase_steps_ = 0;
  }
  Eigen::VectorXf Act(const Scene& scene) override {
    const Robot& robot = scene.robot();
    const Eigen::Vector3d p_WH = task_->GripCentre(scene);
    const Eigen::Vector3d axis_W = task_->Axis_W(scene);
    const Eigen::Vector3d p_WG = robot.X_WG().translation();
    // Fingers close along G's y axis: yaw so that G's y is (anti)parallel to the joint axis. The gripper is
    // symmetric under half turns.
    const double axis_yaw = std::atan2(axis_W.y(), axis_W.x());
    const double yaw = NearestSymmetricYaw(axis_yaw - M_PI / 2, M_PI, robot.yaw());
    ++phase_steps_;
    switch (phase_) {
      case Phase::kApproach: {
        const Eigen::Vector3d above = p_WH + Eigen::Vector3d(0, 0, kApproachHeightM);
        if ((above - p_WG).head<2>().norm() < 0.004 && std::abs(WrapAngle(yaw - robot.yaw())) < 0.03 &&
            std::abs(above.z() - p_WG.z()) < 0.02) {
          Next(Phase::kDescend);
        }
        return ActionTowards(robot, above, yaw, OpenCommand(robot));
      }
      case Phase::kDescend: {
        if (std::abs(p_WG.z() - p_WH.z()) < 0.004 || phase_steps_ > 15) Next(Phase::kClose);
        return ActionTowards(robot, p_WH, yaw, OpenCommand(robot), 0.8);
      }
      case Phase::kClose: {
        if (phase_steps_ > 4) Next(Phase::kPull);
        return ActionTowards(robot, p_WH, yaw, 1.0, 0.5);
      }
      case Phase::kPull: {
        // Aim the grip at the joint position just past the threshold, along the axis from where it is now.
        const double q_goal = task_->success_position_m() + kPullMarginFraction * Range();
        const double q_target = std::min(q_goal, task_->joint().upper_m);
        const Eigen::Vector3d goal = p_WH + (q_target - task_->JointPosition(scene)) * axis_W;
        return ActionTowards(robot, goal, yaw, 1.0);
      }
    }
    return ActionTowards(robot, p_WG, robot.yaw(), 1.0);
  }

 private:
  enum class Phase { kApproach, kDescend, kClose, kPull };
  static constexpr double kApproachHeightM = 0.07;
  void Next(Phase p) {
    phase_ = p;
    phase_steps_ = 0;
  }
  double Range() const { return task_->joint().upper_m - task_->joint().lower_m; }
  // The finger command that opens the fingers to the grip's thickness along the axis plus clearance on
  // both sides (opening = finger_travel_m * (1 - command); robot.h).
  double OpenCommand(const Robot& robot) const {
    const double opening = task_->grip_thickness_m() + 2.0 * kGraspClearanceM;
    return std::clamp(1.0 - opening / robot.config().finger_travel_m, -1.0, 1.0);
  }
  const OpenDrawer* task_;
  Phase phase_ = Phase::kApproach;
  int phase_steps_ = 0;
};

}  // namespace

OpenDrawer::OpenDrawer(const TaskConfig& config) : Task(config) {
  const ObjectConfig& drawer = object("drawer");
  const ShapeConfig& g = drawer.geometry;
  if (g.shape != "compound" || g.parts.empty() || g.parts.back().shape != "box") {
    std::string found = "'" + g.shape + "'";
    if (g.shape == "compound" && !g.parts.empty()) found += " ending in a '" + g.parts.back().shape + "'";
    throw ConfigError(g.where,
                      "object 'drawer': open_drawer needs a compound whose last part is a box (the "
                      "handle's grip), found shape " +
                          found);
  }
  if (!drawer.joint || drawer.joint->parent != "cabinet") {
    const std::string found = drawer.joint ? "parent '" + drawer.joint->parent + "'" : "no joint";
    throw ConfigError(
        g.where, "object 'drawer': open_drawer needs a 'joint:' whose parent is 'cabinet', found " + found);
  }
  const ShapePart& grip = g.parts.back();
  p_DH_ = Eigen::Vector3d(grip.position_m[0], grip.position_m[1], grip.position_m[2]);
  // The joint axis in the drawer frame D (from the nominal poses), then the grip box's extent along it.
  const Eigen::Matrix3d R_KD =
      NominalPose(object("cabinet")).linear().transpose() * NominalPose(drawer).linear();
  const Eigen::Vector3d axis_G = PartRotation(grip).transpose() * R_KD.transpose() *
                                 Eigen::Vector3d(drawer.joint->axis.data()).normalized();
  grip_thickness_m_ =
      Eigen::Vector3d(grip.size_m[0], grip.size_m[1], grip.size_m[2]).cwiseProduct(axis_G).cwiseAbs().sum();
  joint_friction_n_ = drawer.joint->friction_n;
}

TaskSpec OpenDrawer::Spec() {
  TaskSpec spec;
  spec.randomization = {
      {"cabinet_xy_m", {-0.16, -0.08}, {-0.08, 0.08}, "x, y of the cabinet frame's origin, metres"},
      {"cabinet_yaw_rad", {-0.35}, {0.35}, "cabinet yaw about world z, radians"},
      {"joint_friction_n", {2.0}, {6.0}, "friction force of the drawer's slide, newtons"},
  };
  spec.success = {{"open_fraction", 0.9, 0.05, 1.0, "fraction of the joint range the drawer must be open"}};
  spec.metrics = {"open_fraction"};
  spec.objects = {"table", "cabinet", "drawer"};
  return spec;
}

void OpenDrawer::BuildScene(Scene* scene, Rng* rng) {
  const ObjectConfig& cabinet = object("cabinet");
  const ObjectConfig& drawer = object("drawer");
  const std::vector<double> xy = Sample("cabinet_xy_m", rng);
  const double yaw = Sample("cabinet_yaw_rad", rng)[0];
  joint_friction_n_ = Sample("joint_friction_n", rng)[0];
  // The cabinet keeps its nominal height and roll / pitch; the drawer keeps its pose relative to it.
  const Eigen::Isometry3d X_WK0 = NominalPose(cabinet);
  Eigen::Isometry3d X_WK = PlanarPose(xy[0], xy[1], X_WK0.translation().z(), yaw);
  X_WK.linear() = X_WK.linear() * X_WK0.linear();
  const Eigen::Isometry3d X_WD = X_WK * X_WK0.inverse() * NominalPose(drawer);
  for (const ObjectConfig& o : config().objects) {
    if (o.name == "cabinet") {
      scene->AddObject(o, X_WK);
    } else if (o.name == "drawer") {
      scene->AddObject(o, X_WD);
    } else {
      scene->AddObject(o);
    }
  }
  for (const ObjectConfig& o : config().objects) {
    if (!o.joint) continue;
    if (o.name == "drawer") {
      ObjectConfig episode = o;
      episode.joint->friction_n = joint_friction_n_;
      scene->AddJoint(episode);
    } else {
      scene->AddJoint(o);
    }
  }
}

double OpenDrawer::JointPosition(const Scene& scene) const { return scene.JointPosition("drawer"); }

double OpenDrawer::OpenFraction(const Scene& scene) const {
  const JointConfig& j = joint();
  return (JointPosition(scene) - j.lower_m) / (j.upper_m - j.lower_m);
}

double OpenDrawer::success_position_m() const {
  const JointConfig& j = joint();
  return j.lower_m + success_param("open_fraction") * (j.upper_m - j.lower_m);
}

bool OpenDrawer::Success(const Scene& scene) const { return JointPosition(scene) >= success_position_m(); }

double OpenDrawer::DenseReward(const Scene& scene) const {
  if (Success(scene)) return 1.0;
  const double reach = ReachReward((GripCentre(scene) - scene.robot().X_WG().translation()).norm());
  const double grasp = Grasped(scene, "drawer") ? 1.0 : 0.0;
  const double target = success_position_m();
  const double pull = target > 0.0 ? std::clamp(JointPosition(scene) / target, 0.0, 1.0) : 0.0;
  return 0.25 * reach + 0.25 * grasp + 0.5 * pull;
}

std::map<std::string, double> OpenDrawer::Metrics(const Scene& scene) const {
  return {{"open_fraction", OpenFraction(scene)}};
}

Eigen::Vector3d OpenDrawer::GripCentre(const Scene& scene) const { return scene.X_WO("drawer") * p_DH_; }

Eigen::Vector3d OpenDrawer::Axis_W(const Scene& scene) const {
  const Eigen::Vector3d axis_K = Eigen::Vector3d(joint().axis.data()).normalized();
  return scene.X_WO("cabinet").linear() * axis_K;
}

Eigen::VectorXf OpenDrawer::PrivilegedState(const Scene& scene) const {
  const Eigen::Vector3d p_WH = GripCentre(scene);
  const Eigen::Vector3d rel = p_WH - scene.robot().X_WG().translation();
  Eigen::VectorXf s(11);
  s << p_WH.cast<float>(), Axis_W(scene).cast<float>(), static_cast<float>(JointPosition(scene)),
      static_cast<float>(OpenFraction(scene)), rel.cast<float>();
  return s;
}

std::unique_ptr<Expert> OpenDrawer::MakeExpert() const { return std::make_unique<OpenDrawerExpert>(this); }

}  // namespace difftop
