#pragma once
/// Small pieces shared by task classes and their scripted experts.

#include <Eigen/Geometry>
#include <map>
#include <string>

#include "envs/scene.h"
#include "envs/task.h"

namespace difftop {

/// Adds every object of the config to the scene: at the pose in `poses` if it has one, else at its
/// nominal pose; then the joints. Objects are added in config order (determinism).
void AddObjects(const TaskConfig& config, const std::map<std::string, Eigen::Isometry3d>& poses, Scene* scene);

/// A pose on the table: position (x, y, z) and yaw about z.
Eigen::Isometry3d PlanarPose(double x, double y, double z, double yaw);

/// Yaw of a pose's x axis about world z.
double YawOf(const Eigen::Isometry3d& X);

/// Wraps an angle to (-pi, pi].
double WrapAngle(double a);

/// The yaw closest to `reference` among `yaw + k * period` (for symmetric objects: a cube has period
/// pi / 2).
double NearestSymmetricYaw(double yaw, double period, double reference);

/// ManiSkill's distance shaping for dense rewards: 1 at distance 0, falling smoothly towards 0,
/// 1 - tanh(scale * distance_m) (0.24 at 20 cm for the default scale 5 per metre).
double ReachReward(double distance_m, double scale = 5.0);

/// Both gripper fingers touch body `name` (Scene::FingersTouching): the grasp stage of dense rewards.
bool Grasped(const Scene& scene, const std::string& name);

/// A proportional controller in the normalized action space: moves the TCP towards p_WT and yaw_T
/// (components the robot does not actuate are ignored), with the given gripper command. `gain` scales
/// the step (1: reach the target in one control step when it is within max_delta). With absolute
/// position actions (RobotConfig::position_actions) x, y, z carry the position that step reaches.
Eigen::VectorXf ActionTowards(const Robot& robot, const Eigen::Vector3d& p_WT, double yaw_T, double gripper,
                              double gain = 1.0);

}  // namespace difftop
