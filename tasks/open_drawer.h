#pragma once
/// open_drawer: grasp the handle of a drawer and pull it open along its slide.
///
/// Objects: table (static, top at z = 0); cabinet (static, usually a compound of boxes open at the
/// front); drawer (dynamic compound: a tray, a front panel and a handle) attached to the cabinet by its
/// `joint:` (a prismatic joint along joint.axis in the cabinet frame K, range [lower_m, upper_m], with
/// Coulomb friction joint.friction_n; envs/scene.h). The drawer's last compound part is the handle's grip:
/// the bar the expert grasps. It must be a box; the constructor checks this and that the drawer's joint
/// names the cabinet as parent (located ConfigError otherwise).
/// Randomization: cabinet_xy_m (2: x, y of K's origin, metres), cabinet_yaw_rad (1: yaw of K about world
/// z), joint_friction_n (1: the slide's friction force for the episode, newtons; it replaces
/// joint.friction_n). The drawer keeps its nominal pose relative to the cabinet and starts closed (joint
/// position 0, the nominal pose).
/// Success: joint position q >= lower_m + success.open_fraction * (upper_m - lower_m).
/// Metrics: open_fraction = (q - lower_m) / (upper_m - lower_m) (0 closed, 1 at the upper limit).
/// Dense reward (docs/rewards.md): 1 on success; else 0.25 reach + 0.25 grasp + 0.5 pull, with reach =
/// ReachReward(|p_WH - p_WG|), grasp = 1 while both fingers touch the drawer, pull = clamp(q /
/// success_position_m(), 0, 1) (counted with or without a grasp: the joint's progress is the task).
/// PrivilegedState (11): p_WH (3: centre of the grip H, metres), the joint axis in world (3, unit),
/// q (1, metres), open fraction (1), p_WH - p_WG (3, metres).
/// Expert: turn so that the fingers close along the joint axis (the bar lies across it), move above the
/// grip with the fingers half open (one finger will pass between the bar and the front panel), descend
/// until the TCP is at the grip's centre, close, then pull along the joint axis (read from the config,
/// rotated into world by the cabinet's pose) until q is past the success threshold, and hold.

#include <Eigen/Geometry>

#include "envs/task.h"

namespace difftop {

class OpenDrawer : public Task {
 public:
  /// Throws ConfigError (located at the drawer) if the drawer is not a compound ending in a box grip or
  /// its joint's parent is not the cabinet.
  explicit OpenDrawer(const TaskConfig& config);
  static TaskSpec Spec();
  void BuildScene(Scene* scene, Rng* rng) override;
  bool Success(const Scene& scene) const override;
  std::map<std::string, double> Metrics(const Scene& scene) const override;
  Eigen::VectorXf PrivilegedState(const Scene& scene) const override;
  double DenseReward(const Scene& scene) const override;
  std::unique_ptr<Expert> MakeExpert() const override;

  /// The drawer's joint as configured (its friction_n is replaced by joint_friction_n() in the scene).
  const JointConfig& joint() const { return *object("drawer").joint; }
  /// Joint position q of the drawer (metres along the axis from the closed pose).
  double JointPosition(const Scene& scene) const;
  /// (q - lower_m) / (upper_m - lower_m).
  double OpenFraction(const Scene& scene) const;
  /// The joint position at which the task succeeds.
  double success_position_m() const;
  /// Centre of the handle's grip in world, p_WH.
  Eigen::Vector3d GripCentre(const Scene& scene) const;
  /// The joint axis in world (unit; positive opens).
  Eigen::Vector3d Axis_W(const Scene& scene) const;
  /// Extent of the grip box along the joint axis (what the fingers close on), metres.
  double grip_thickness_m() const { return grip_thickness_m_; }
  /// The joint friction of the current episode (sampled by BuildScene), newtons.
  double joint_friction_n() const { return joint_friction_n_; }

 private:
  Eigen::Vector3d p_DH_;  // grip centre in the drawer frame
  double grip_thickness_m_ = 0.0;
  double joint_friction_n_ = 0.0;
};

}  // namespace difftop
