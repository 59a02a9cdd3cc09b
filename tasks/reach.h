#pragma once
/// reach: move the gripper's TCP to a random target point in the workspace (the simplest task to learn
/// online; the rl/ module's first benchmark).
///
/// Objects: table (static, top at z = 0), target (a static visual-only sphere, collision: false, that marks
/// the goal in the images).
/// Randomization: target_xyz_m (3: x, y, z of the target point).
/// Success: the TCP is within success.distance_m of the target.
/// Reward (dense, in [0, 1]): 1 - tanh(reward_scale * d), d = |p_target - p_TCP| in metres,
/// reward_scale = success.reward_scale_per_m (default 5); 1 only at d = 0, and it rises monotonically as
/// the TCP gets closer, so success (d < distance_m) gives at least 1 - tanh(scale * distance_m).
/// Metrics: distance_m (d).
/// PrivilegedState (6): p_WTarget (3), p_WTarget - p_WG (3).
/// Expert: a proportional step towards the target (tasks/common.h ActionTowards), fingers as they are.

#include "envs/task.h"

namespace difftop {

class Reach : public Task {
 public:
  explicit Reach(const TaskConfig& config) : Task(config) {}
  static TaskSpec Spec();
  void BuildScene(Scene* scene, Rng* rng) override;
  bool Success(const Scene& scene) const override;
  std::map<std::string, double> Metrics(const Scene& scene) const override;
  Eigen::VectorXf PrivilegedState(const Scene& scene) const override;
  double DenseReward(const Scene& scene) const override;
  std::unique_ptr<Expert> MakeExpert() const override;
  const Eigen::Vector3d& target() const { return target_; }
  /// |p_target - p_TCP|, metres.
  double Distance(const Scene& scene) const;

 private:
  Eigen::Vector3d target_ = Eigen::Vector3d::Zero();
};

}  // namespace difftop
