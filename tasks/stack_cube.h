#pragma once
/// stack_cube: pick a cube and place it on another cube; success when it rests on it and is released.
///
/// Objects: table (static, top at z = 0), cube (dynamic, the one to pick; 4 cm in the shipped YAML),
/// base (the one to stack on; 5 cm, dynamic and heavier in the shipped YAML; static also works). Both
/// are boxes standing on the table.
/// Randomization: cube_xy_m (2), cube_yaw_rad (1), base_xy_m (2), base_yaw_rad (1). The base is placed
/// first; the cube's position is redrawn (up to 1000 times) until the two centres are at least
/// min_separation_m() apart (the sum of both footprints' half diagonals plus 3 cm, so the open fingers
/// fit between them); ranges too small for that throw ConfigError.
/// Success: the cube rests on the base and the robot has let go of it:
///   - height: |z of the cube's bottom face - z of the base's top face| <= success.height_tolerance_m,
///   - xy: the horizontal distance between the two centres <= success.xy_tolerance_m (2 cm by default,
///     so the picked cube's centre lies over the 5 cm base's top face),
///   - at rest: the cube's linear speed <= success.rest_speed_mps,
///   - released: no robot link touches the cube (Scene::RobotTouches).
/// Faces are the boxes' nominal faces along their own z axes (half their size_m[2] from the centre),
/// which is exact while the cubes stand upright.
/// Metrics: xy_offset_m (the horizontal centre distance above), height_error_m (signed: cube bottom minus
/// base top, metres; 0 when resting on it, negative when it has sunk below, e.g. beside the base).
/// Dense reward (docs/rewards.md): 1 on success; once the cube sits on the base (height and xy within
/// their tolerances, still held or moving): 0.8 + 0.1 released + 0.1 * (1 - tanh(10 * cube speed));
/// before that: 0.2 reach + 0.2 grasp + 0.4 grasp * place, with reach = ReachReward(|p_WCube - p_WG|),
/// grasp = 1 while both fingers touch the cube, place = ReachReward(|p_WCube - p_goal|) for p_goal the
/// cube's resting centre on the base's top face.
/// PrivilegedState (20): p_WCube (3), cube quaternion (x, y, z, w) (4), p_WBase (3), base quaternion (4),
/// p_WCube - p_WG (3), p_WBase - p_WCube (3). Quaternions have w >= 0.
/// Expert: choose, among the cube's quarter-turn-symmetric grasp yaws, the one whose finger axis points
/// away from the base and is nearest the current yaw; move above the cube, descend, close, lift so the
/// cube's bottom clears the base by 4 cm, carry it until the cube's centre (not the TCP: the grasp may
/// be off-centre) is over the base's centre with its faces turned parallel to the base's, descend until
/// the cube's bottom is within a few millimetres of the base's top (or stops moving), open, and retreat
/// upwards.

#include "envs/task.h"

namespace difftop {

class StackCube : public Task {
 public:
  explicit StackCube(const TaskConfig& config) : Task(config) {}
  static TaskSpec Spec();
  void BuildScene(Scene* scene, Rng* rng) override;
  bool Success(const Scene& scene) const override;
  std::map<std::string, double> Metrics(const Scene& scene) const override;
  Eigen::VectorXf PrivilegedState(const Scene& scene) const override;
  double DenseReward(const Scene& scene) const override;
  std::unique_ptr<Expert> MakeExpert() const override;

  /// Half heights of the two boxes (size_m[2] / 2), metres.
  double cube_half_height() const;
  double base_half_height() const;
  /// Smallest distance between the two centres at reset, metres.
  double min_separation_m() const;
  /// Signed gap between the cube's bottom face and the base's top face, metres.
  double HeightError(const Scene& scene) const;
  /// Horizontal distance between the cube's and the base's centres, metres.
  double XyOffset(const Scene& scene) const;
};

}  // namespace difftop
