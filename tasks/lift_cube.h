#pragma once
/// lift_cube: grasp a cube at a random pose on the table and lift it.
///
/// Objects: table (static, top at z = 0), cube (dynamic).
/// Randomization: cube_xy_m (2: x, y of the cube centre), cube_yaw_rad (1).
/// Success: the cube's centre is at least success.lift_height_m above its initial height and the robot
/// touches it (it is held, not tossed).
/// Metrics: lift_height_m (current height of the cube above its initial height).
/// Dense reward (docs/rewards.md): 1 on success; else 0.25 reach + 0.25 grasp + 0.5 lift, with reach =
/// ReachReward(|p_WCube - p_WG|), grasp = 1 while both fingers touch the cube, lift = grasp *
/// clamp(lift_height_m / success.lift_height_m, 0, 1).
/// PrivilegedState (10): p_WCube (3), cube orientation quaternion (x, y, z, w) (4), p_WCube - p_WG (3).
/// Expert: align yaw to the nearest cube face (the cube is symmetric under quarter turns), move above
/// it, descend, close, lift.

#include "envs/task.h"

namespace difftop {

class LiftCube : public Task {
 public:
  explicit LiftCube(const TaskConfig& config) : Task(config) {}
  static TaskSpec Spec();
  void BuildScene(Scene* scene, Rng* rng) override;
  bool Success(const Scene& scene) const override;
  std::map<std::string, double> Metrics(const Scene& scene) const override;
  Eigen::VectorXf PrivilegedState(const Scene& scene) const override;
  double DenseReward(const Scene& scene) const override;
  std::unique_ptr<Expert> MakeExpert() const override;
  double initial_height() const { return z0_; }

 private:
  double z0_ = 0.0;
};

}  // namespace difftop
