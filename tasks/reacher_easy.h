#pragma once
/// reacher_easy: DeepMind Control's reacher-easy in Bullet. A two-link planar arm turns about two
/// vertical hinges and must put its fingertip on a target.
///
/// Model (dm_control suite/reacher.xml): the shoulder at the origin, 1 cm above the ground; the `arm`
/// link (a capsule of length arm.height_m = 0.12 m along the link) to the wrist; the `hand` link (a
/// capsule of length hand.height_m = 0.1 m from the wrist) carrying the `finger` (a sphere of radius
/// 0.01 m) at finger.position_m[0] = 0.12 m from the wrist. Masses from the YAML (DMC's, from geom
/// density 1000 kg/m^3: 0.0419, 0.0356 + 0.0042 kg). The shoulder turns freely, the wrist within
/// +-160 degrees; viscous damping 0.01 N m s/rad on both, contacts disabled. One fixed-base Featherstone
/// multibody (tasks/articulation.h); `target` (a static visual-only sphere whose radius_m is the target
/// size: 0.05 for easy, DMC's _BIG_TARGET; a `base: reacher_easy` variant with radius 0.015 is DMC's
/// hard) and `ground` are scenery. Robot: kind `none`, actions [shoulder, wrist].
/// Action (2): joint torques, times 0.05 N m (DMC's motor gear), clipped to [-1, 1].
/// Timing: control_hz 50 (DMC's control timestep 0.02 s), physics_hz 500, horizon_steps 1000 (DMC's
/// 20 s episode).
/// Randomization (DMC's): shoulder_rad (1, uniform in [-pi, pi]), wrist_rad (1, within the wrist's
/// range), target_angle_rad (1, [0, 2 pi]) and target_radius_m (1, [0.05, 0.2]): the target at
/// radius * (sin(angle), cos(angle)). The arm starts at rest.
/// Success and reward (DMC's, dense and sparse alike): 1 when the fingertip is within target radius +
/// finger radius of the target's centre (tolerance(distance, (0, radii)), margin 0), else 0.
/// Metrics: distance_m (fingertip to the target's centre).
/// PrivilegedState (6, DMC's observation): joint positions (shoulder, wrist; radians, as simulated: the
/// shoulder's is not wrapped), to_target (target - fingertip, x and y, metres), joint velocities (2).
/// Expert: inverse kinematics of the target (the elbow solution nearest the current wrist angle, kept
/// inside the wrist's range), then a saturated joint PD towards it.

#include "envs/task.h"

class btMultiBody;

namespace difftop {

class ReacherEasy : public Task {
 public:
  /// Throws ConfigError (located at the robot) unless the robot is kind none with actions [shoulder,
  /// wrist], or (at the object) unless arm and hand are dynamic capsules, finger a dynamic sphere and
  /// target a static sphere.
  explicit ReacherEasy(const TaskConfig& config);
  static TaskSpec Spec();
  void BuildScene(Scene* scene, Rng* rng) override;
  bool Success(const Scene& scene) const override;
  std::map<std::string, double> Metrics(const Scene& scene) const override;
  Eigen::VectorXf PrivilegedState(const Scene& scene) const override;
  void ApplyAction(Scene* scene, const Eigen::VectorXf& action) override;
  void ApplySubstep(Scene* scene, int s, int n) override;
  std::unique_ptr<Expert> MakeExpert() const override;

  static constexpr double kTorqueNm = 0.05;                // torque at action 1 (DMC's gear)
  static constexpr double kWristLimitRad = 160.0 * M_PI / 180.0;

  /// Fingertip and target centre in world, metres.
  Eigen::Vector3d Fingertip(const Scene& scene) const;
  Eigen::Vector3d TargetCentre(const Scene& scene) const;
  /// Joint positions and velocities (0: shoulder, 1: wrist).
  double joint_position(int j) const;
  double joint_velocity(int j) const;
  /// Shoulder to wrist, and wrist to fingertip, metres.
  double upper_length() const { return object("arm").geometry.height_m; }
  double lower_length() const { return object("finger").position_m[0]; }
  /// Target radius + finger radius: the reach tolerance.
  double radii() const;

 private:
  btMultiBody* body_ = nullptr;
  Eigen::Vector2d torque_ = Eigen::Vector2d::Zero();
};

}  // namespace difftop
