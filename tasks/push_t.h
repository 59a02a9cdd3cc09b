#pragma once
/// push_t: push a T-shaped block with a round pusher until it covers a fixed target footprint (Diffusion
/// Policy's Push-T, on a Bullet table).
///
/// Objects: table (static, top at z = 0); block (dynamic): the T, a box or a compound of boxes with zero
/// roll and pitch (parts[0] the bar, parts[1] the stem), origin at the footprint's centroid; goal
/// (static, `collision: false`): a 1 mm thick copy of the block's footprint flush with the table top at
/// the target pose, so image policies see where the block must go (its footprint must equal the
/// block's; checked at construction).
/// Scale: the shipped YAML doubles assets/meshes/t_block.obj (bar 0.2 x 0.05 m, stem 0.05 x 0.15 m,
/// 0.03 m high, 0.3 kg). Coverage is relative, so the bigger T relaxes the absolute precision the 0.95
/// threshold needs (a shift along the bar costs 5% at 4.4 mm instead of 2.2 mm), and the 12 mm pusher
/// fits beside the stem under the bar. The T spans 29% of the 0.7 m workspace (Diffusion Policy's: 23%
/// of its 512 px window). The pusher moves in the plane with its bottom 4 mm above the table
/// (actions [x, y], 25 mm per step at most); the horizon is 300 steps at 10 Hz as in Diffusion Policy.
/// Physics (YAML): friction 0.5 between block and table, 0.25 between pusher and block, linear and
/// angular damping 0.5, 20 solver iterations; the expert's success rate is the same (100/100) with
/// pusher friction 0.6, without linear damping, or with a 0.1 kg block, so these are not knife-edge.
///
/// Target: success.target_x_m, success.target_y_m, success.target_yaw_rad (default: the table centre,
/// yaw pi/4 as in Diffusion Policy).
/// Randomization: block_offset_m (1): distance of the block's centroid from the target position;
/// block_direction_rad (1): direction of that offset in the world; block_yaw_rad (1): the block's yaw;
/// pusher_xy_m (2): the pusher's start (x, y), redrawn (up to 1000 times, else ConfigError) until the
/// pusher clears the block's footprint by 1 cm. The default offsets (0.08 to 0.15 m) keep the initial
/// coverage below 0.35, so every episode needs real pushing.
/// Success: coverage >= success.coverage (default 0.95), where coverage = area(block footprint ∩ target
/// footprint) / area(target footprint): the exact polygon intersection (Boost.Geometry, without its
/// integer rescaling, so exact up to rounding) of the planar footprints at the block's x, y and yaw.
/// Failure (ends the episode early): the block tipped over (its z axis more than 0.5 rad from vertical) or
/// fell off the table.
/// Metrics: coverage, position_error_m (|p_WB - p_WTarget| in the plane), yaw_error_rad (|wrapped yaw
/// difference|).
/// Dense reward (docs/rewards.md): 1 on success; else 0.1 reach + 0.3 pose + 0.6 cover, with reach =
/// ReachReward(gap between the pusher disc and the block's footprint), pose = ReachReward(position_error_m
/// + 0.05 m/rad * yaw_error_rad), cover = clamp(coverage / success.coverage, 0, 1).
/// PrivilegedState (9): p_WB (x, y), sin(yaw_B), cos(yaw_B), p_WB - p_WTarget (x, y), wrap(yaw_B -
/// yaw_Target), the pusher's position in the block frame p_BP (x, y). Metres and radians.
///
/// Expert (tasks/push_t_expert.h, its phases and planner; the geometry in tasks/push_t_geometry.h): a
/// state-feedback pushing controller on a quasi-static model. It considers normal pushes at
/// points 1 cm apart along the footprint's edges (plus each edge's point in line with the centroid),
/// keeping those where the pusher disc touches only that edge all along its last 6 mm of approach, and
/// predicts each one's motion per metre pushed with an ellipsoidal limit surface: (dp_B, dyaw) =
/// (c^2 n, tau) / (c^2 + tau^2), with tau = r x n for contact point r and inward normal n, and c the
/// footprint's radius of gyration. It picks the push with the largest predicted reduction of the
/// squared weighted pose error (x, y, w * yaw; w = the coverage-equivalent length of one radian, from
/// the footprint) per control step, counting the approach: the shortest path through a visibility graph
/// whose nodes sit 15 mm off the T's convex corners, every segment keeping the pusher 5 mm clear of the
/// block, so the block is never knocked on the way. It then pushes along the normal while tracking the
/// contact point on the moving block, 1.5 to 8 mm per step, until the predicted gain of pushing further
/// turns non-positive, backs off to the approach point, and chooses again. "Rotate" pushes (far from
/// the centroid) and "translate" pushes (through it) alternate as the error demands and shrink to
/// millimetres near the target. Once coverage reaches success.coverage + 0.02 (at most 0.995) it backs
/// away and holds still.
/// Modes (Expert::mode(), drawn uniformly at Reset): the lever it uses for rotation pushes (pushes whose
/// line of force passes more than c / 3 from the centroid): "bar_left" or "bar_right" (that half of the
/// bar, pushed on its top face or its underside), or "stem" (the stem's sides). Pushes closer to the
/// centroid may use any face, and when no push of the mode helps, any push is allowed. The
/// demonstrations thus hold three distinct contact strategies for the same states.
/// Measured (`difftop demos --task push_t --episodes 100`): the expert succeeds on 100/100 of the demo
/// seeds (episodes of 47 to 273 steps, median 131; about 0.1 s of CPU each), and on 100/100 evaluation
/// seeds (100000 on).

#include <Eigen/Geometry>
#include <vector>

#include "envs/task.h"

namespace difftop {

class PushT : public Task {
 public:
  /// Throws ConfigError (located at the object) when the block is not a compound of unrotated boxes
  /// with one connected footprint, or the goal's footprint differs from the block's.
  explicit PushT(const TaskConfig& config);
  static TaskSpec Spec();
  void BuildScene(Scene* scene, Rng* rng) override;
  bool Success(const Scene& scene) const override;
  std::map<std::string, double> Metrics(const Scene& scene) const override;
  /// The episode ends early when the block tipped over (tilt > 0.5 rad) or fell off the table.
  bool Failed(const Scene& scene, std::string* why) const override;
  Eigen::VectorXf PrivilegedState(const Scene& scene) const override;
  double DenseReward(const Scene& scene) const override;
  std::unique_ptr<Expert> MakeExpert() const override;

  /// Coverage of the target footprint by the block's footprint at pose X_WB (only x, y and the yaw
  /// matter), in [0, 1].
  double Coverage(const Eigen::Isometry3d& X_WB) const;
  /// The target pose of the block (z: its resting height).
  Eigen::Isometry3d X_WTarget() const;
  /// The block's footprint in its own frame B (origin at the centroid): a simple polygon,
  /// counter-clockwise, without collinear vertices, metres.
  const std::vector<Eigen::Vector2d>& footprint_B() const { return footprint_B_; }
  double footprint_area_m2() const { return area_m2_; }
  /// For each footprint edge i (from vertex i to i + 1): the index of the block part it lies on.
  const std::vector<int>& edge_part() const { return edge_part_; }
  /// Height of the block's centroid when it rests on the table.
  double rest_height_m() const { return rest_height_m_; }

 private:
  std::vector<Eigen::Vector2d> footprint_B_;
  std::vector<int> edge_part_;
  std::vector<Eigen::Vector2d> target_W_;  // the footprint at the target pose
  double area_m2_ = 0.0;
  double rest_height_m_ = 0.0;
};

}  // namespace difftop
