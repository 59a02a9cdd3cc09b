#pragma once
/// peg_insertion: grasp a square peg standing on the table and insert it into a square hole through a
/// block, with a few millimetres of clearance. Contact-rich: the peg must be aligned in position and yaw.
///
/// Objects: table (static, top at z = 0); peg (dynamic box standing upright; its size_m is replaced per
/// episode by peg_width_m x peg_width_m x peg_height_m); hole (a block, static in the shipped YAML,
/// written in the YAML as `shape: box` whose size_m gives the block's outer extents; the class cuts a
/// square hole of side peg_width_m + success.clearance_m through its centre, top to bottom, and builds
/// it as a compound of four boxes: two walls spanning the block along y at +-x, two between them at
/// +-y). The block stands on the table, so the table is the hole's bottom: the deepest insertion is
/// the block's height. Both must be boxes; the constructor throws ConfigError otherwise, or when the
/// widest peg plus the clearance leaves walls under 5 mm, or when the widest peg does not fit between
/// the open fingers with 1 cm to spare (opening 2 * robot.finger_travel_m).
/// Randomization: peg_width_m (1), peg_height_m (1), peg_xy_m (2: x, y of the peg's centre),
/// peg_yaw_rad (1), hole_xy_m (2: x, y of the block's centre), hole_yaw_rad (1). The block is placed
/// first; the peg's position is redrawn (up to 1000 times) until the footprints' circumscribed circles
/// are at least 3 cm apart (ConfigError if the ranges leave no room).
/// Frames: P (peg; origin at its centre, z along its long axis), H (hole; origin at the centre of the
/// hole's top opening, z up, x and y along the hole's sides).
/// Success: InsertionDepth >= success.insertion_depth_m and the peg's axis is within
/// success.max_tilt_rad of vertical. Release is not required.
/// Metrics: insertion_depth_m (InsertionDepth: how far the peg's bottom-face centre is below the hole's
/// top, metres, along H's z; when that centre is outside the hole's square footprint, |x| or |y| > side / 2
/// in H, it is capped at 0, so a peg standing beside the block does not count as inserted; negative
/// while above the top), xy_misalignment_m (horizontal distance from the peg's bottom-face centre to the
/// hole's axis, metres).
/// Dense reward (docs/rewards.md): 1 on success; else 0.2 reach + 0.2 grasp + 0.3 grasp * align + 0.3
/// insert, with reach = ReachReward(|p_WP - p_WG|), grasp = 1 while both fingers touch the peg, align =
/// ReachReward(distance from the peg's bottom-face centre to the hole's opening, not counting depth below
/// it, scale 10 per metre), insert = clamp(insertion_depth_m / success.insertion_depth_m, 0, 1).
/// PrivilegedState (29): p_WP (3), peg quaternion (x, y, z, w; w >= 0) (4), p_WH (3), hole quaternion
/// (4), peg width, peg height, hole side (3, metres), p_WP - p_WG (3), p_WH - (peg's bottom-face centre)
/// (3), then the yaw features of YawFeatures (6, indices 23-28): sin and cos of 4x the peg's yaw, of 4x
/// the hole's yaw, the peg's yaw relative to the gripper's and the hole's relative to the peg's, each
/// folded to the quarter turn [-pi/4, pi/4] (the yaw turns the expert commands to grasp and to align).
/// The square's yaw has period pi/2, so these are equal for its four equivalent yaws and continuous where
/// the yaw itself crosses a fold (+-45 deg, +-135 deg); the quaternions are neither, and the expert's yaw
/// commands are functions of the folded yaws (docs/peg_insertion_findings.md).
/// Expert: grasp the peg 13 mm below its top (the fingertips end 25 mm below it, so they stay clear of
/// the block at full depth) with the finger axis nearest the gripper's yaw at the start (a function of the
/// peg's yaw alone, so a policy can regress it); lift the peg's bottom
/// 3 cm above the hole; servo its bottom-face centre (not the TCP: the grasp may be off-centre or tilted)
/// to 1.5 cm above the hole's axis, within 1 mm, with its faces turned parallel to the hole's (within
/// 0.02 rad); then descend in small steps, each target 4 mm below the TCP's actual height (so a blocked
/// peg is pushed by a 4 mm lead, never by a lead that winds up), correcting every step:
///   - guarded entry: until the bottom is 3 mm in, it holds above the opening and re-aligns whenever the
///     xy error exceeds 1.5 mm or the yaw error 0.03 rad;
///   - once in, it servos the peg's axis at the TCP's height (instead of the bottom) onto the hole's axis,
///     so the walls hold the bottom while the grasp pivots a peg that tilted in the fingers upright;
///   - if the peg stalls (under 0.5 mm of progress for 2 steps) short of the required depth, it backs out
///     to 1 cm above the hole, re-aligns and descends again with a small alternating yaw wiggle that grows
///     with each retry (its sign drawn from the expert's Rng).
/// At full depth (the table), or deep enough and stalled, it opens and retreats upwards.

#include "envs/task.h"

namespace difftop {

class PegInsertion : public Task {
 public:
  /// Throws ConfigError for the geometry problems listed above.
  explicit PegInsertion(const TaskConfig& config);
  static constexpr int kYawFeatureDim = 6;
  static constexpr int kStateDim = 23 + kYawFeatureDim;
  static TaskSpec Spec();
  void BuildScene(Scene* scene, Rng* rng) override;
  bool Success(const Scene& scene) const override;
  std::map<std::string, double> Metrics(const Scene& scene) const override;
  Eigen::VectorXf PrivilegedState(const Scene& scene) const override;
  double DenseReward(const Scene& scene) const override;
  std::unique_ptr<Expert> MakeExpert() const override;

  /// The episode's geometry (set by BuildScene), metres.
  double peg_width() const { return peg_width_; }
  double peg_height() const { return peg_height_; }
  double hole_side() const { return hole_side_; }
  double hole_depth() const { return hole_depth_; }
  /// Pose of the hole frame H (centre of the top opening) in world.
  Eigen::Isometry3d X_WH(const Scene& scene) const;
  /// Centre of the peg's bottom face in world.
  Eigen::Vector3d PegBottom(const Scene& scene) const;
  double InsertionDepth(const Scene& scene) const;
  double XyMisalignment(const Scene& scene) const;
  /// Angle between the peg's long axis and world z, radians.
  double PegTilt(const Scene& scene) const;

  /// The yaw features of PrivilegedState (indices 23-28) for the peg's, the hole's and the gripper's yaws
  /// (radians, about world z): sin(4 peg_yaw), cos(4 peg_yaw), sin(4 hole_yaw), cos(4 hole_yaw),
  /// FoldQuarterTurn(peg_yaw - gripper_yaw), FoldQuarterTurn(hole_yaw - peg_yaw). Unchanged when peg_yaw
  /// or hole_yaw moves by a quarter turn; the last two jump (by pi/2) only where their difference is at
  /// +-pi/4, where the expert's turn changes direction.
  static Eigen::Matrix<float, kYawFeatureDim, 1> YawFeatures(double peg_yaw, double hole_yaw, double gripper_yaw);
  /// The angle plus a multiple of pi/2 that lies in [-pi/4, pi/4].
  static double FoldQuarterTurn(double angle);

  /// The hole block's geometry for a hole of side `side` through a block of outer extents `outer_m`:
  /// a compound of four boxes centred on the block's centre.
  static ShapeConfig HoleBlockShape(const std::array<double, 3>& outer_m, double side);

 private:
  double peg_width_ = 0.0;
  double peg_height_ = 0.0;
  double hole_side_ = 0.0;
  double hole_depth_ = 0.0;
};

}  // namespace difftop
