#include "tasks/common.h"

#include <algorithm>
#include <cmath>

namespace difftop {

void AddObjects(const TaskConfig& config, const std::map<std::string, Eigen::Isometry3d>& poses, Scene* scene) {
  for (const ObjectConfig& o : config.objects) {
    auto it = poses.find(o.name);
    if (it != poses.end()) {
      scene->AddObject(o, it->second);
    } else {
      scene->AddObject(o);
    }
  }
  for (const ObjectConfig& o : config.objects) {
    if (o.joint) scene->AddJoint(o);
  }
}

Eigen::Isometry3d PlanarPose(double x, double y, double z, double yaw) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(x, y, z);
  X.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return X;
}

double YawOf(const Eigen::Isometry3d& X) { return std::atan2(X.linear()(1, 0), X.linear()(0, 0)); }

double WrapAngle(double a) {
  a = std::fmod(a + M_PI, 2.0 * M_PI);
  if (a <= 0.0) a += 2.0 * M_PI;
  return a - M_PI;
}

double NearestSymmetricYaw(double yaw, double period, double reference) {
  const double k = std::round((reference - yaw) / period);
  return yaw + k * period;
}

double ReachReward(double distance_m, double scale) { return 1.0 - std::tanh(scale * std::max(distance_m, 0.0)); }

bool Grasped(const Scene& scene, const std::string& name) { return scene.FingersTouching(name) == 2; }

Eigen::VectorXf ActionTowards(const Robot& robot, const Eigen::Vector3d& p_WT, double yaw_T, double gripper,
                              double gain) {
  const RobotConfig& rc = robot.config();
  const Eigen::Vector3d d = gain * (p_WT - robot.X_WG().translation()) / rc.max_delta_pos_m;
  const double dyaw = rc.max_delta_yaw_rad > 0 ? gain * WrapAngle(yaw_T - robot.yaw()) / rc.max_delta_yaw_rad : 0.0;
  Eigen::VectorXf a(rc.action_dim());
  for (int i = 0; i < rc.action_dim(); ++i) {
    const std::string& c = rc.actions[i];
    double v = 0.0;
    const int axis = RobotConfig::PositionAxis(c);
    if (axis >= 0) v = d[axis];
    if (axis >= 0 && rc.absolute_positions()) {
      // The same step, sent as the position it reaches.
      const double p = robot.X_WG().translation()[axis] + std::clamp(v, -1.0, 1.0) * rc.max_delta_pos_m;
      v = rc.NormalizedPosition(axis, p);
    }
    if (c == "yaw") v = dyaw;
    if (c == "gripper") v = gripper;
    a[i] = static_cast<float>(std::clamp(v, -1.0, 1.0));
  }
  return a;
}

}  // namespace difftop
