#pragma once
/// The Task extension point: a task is one class + one YAML + one registry line + its contract test
/// (docs/adding_a_task.md). Variants are YAML files for the same class (`base: <config>`), never subclasses.
///
///   class LiftCube : public Task {
///    public:
///     explicit LiftCube(const TaskConfig& config) : Task(config) {}
///     static TaskSpec Spec();                  // declared randomization ranges and success parameters
///     void BuildScene(Scene* scene, Rng* rng) override;  // add objects, randomized
///     bool Success(const Scene& scene) const override;
///     std::map<std::string, double> Metrics(const Scene& scene) const override;
///     Eigen::VectorXf PrivilegedState(const Scene& scene) const override;
///     std::unique_ptr<Expert> MakeExpert() const override;
///   };
///
/// A Task instance belongs to one Env: BuildScene may store the episode's randomized quantities (a goal
/// pose, a peg size) in members for Success/Metrics/experts to read, and ApplyAction the last action (a
/// reward that penalizes effort reads it). Everything else is const.
///
/// Tasks without the gripper (robot kind `none`, envs/robot.h: the control tasks) build their own
/// actuated bodies in BuildScene and override ApplyAction / ApplySubstep; config.robot.actions names
/// their action components, so Env::action_dim() is unchanged for everything that reads it.
///
/// Rewards: Reward() is what Env::Step returns. Its default follows the config's `reward:` choice:
/// DenseReward() (the class's staged reward, default: the sparse one) or SparseReward() (1 on success).

#include <Eigen/Core>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/rng.h"
#include "envs/scene.h"
#include "envs/task_config.h"

namespace difftop {

/// What a task class reads from the uniform config, with defaults (the loader validates against it).
struct TaskSpec {
  struct Range {
    std::string name;
    std::vector<double> low, high;  // defaults; their length is the required dimension
    std::string doc;
  };
  struct Param {
    std::string name;
    double value;  // default
    double min, max;
    std::string doc;
  };
  std::vector<Range> randomization;
  std::vector<Param> success;
  std::vector<std::string> metrics;  // metrics the class computes (besides "success")
  std::vector<std::string> objects;  // object names the class needs in `objects`
};

/// A scripted oracle: reads privileged state, acts only through the normalized action interface.
class Expert {
 public:
  virtual ~Expert() = default;
  /// Starts an episode; `rng` drives the expert's own choices (e.g. which contact strategy).
  virtual void Reset(Rng* rng) = 0;
  /// The next normalized action (robot.action_dim() values in [-1, 1]).
  virtual Eigen::VectorXf Act(const Scene& scene) = 0;
  /// Short label of the strategy chosen at Reset (for multimodal experts), e.g. "left".
  virtual std::string mode() const { return ""; }
};

class Task {
 public:
  explicit Task(TaskConfig config) : config_(std::move(config)) {}
  virtual ~Task() = default;
  const TaskConfig& config() const { return config_; }

  /// Adds the episode's objects to `scene` (the robot is already there), randomized with `rng`.
  virtual void BuildScene(Scene* scene, Rng* rng) = 0;
  virtual bool Success(const Scene& scene) const = 0;
  /// Task metrics (without "success"), e.g. {"coverage": 0.97}. Default: none.
  virtual std::map<std::string, double> Metrics(const Scene& /*scene*/) const { return {}; }
  /// Privileged low-dimensional object state; the class documents the layout.
  virtual Eigen::VectorXf PrivilegedState(const Scene& scene) const = 0;
  /// Per-step reward (what Env::Step returns). Default: DenseReward or SparseReward, as the config's
  /// `reward:` says (dense when absent).
  virtual double Reward(const Scene& scene) const {
    return config_.reward_kind() == "sparse" ? SparseReward(scene) : DenseReward(scene);
  }
  /// 1 on success, else 0.
  double SparseReward(const Scene& scene) const { return Success(scene) ? 1.0 : 0.0; }
  /// The class's shaped reward: in [0, 1] every step, exactly 1 on success, staged (reach, grasp, lift /
  /// push / pull, place; docs/rewards.md). Default: SparseReward.
  virtual double DenseReward(const Scene& scene) const { return SparseReward(scene); }
  /// Applies one control step's action (Env::action_dim() values, unclipped: the receiver clips) before
  /// the control period's physics substeps. Default: the robot's controller (Robot::SetAction).
  virtual void ApplyAction(Scene* scene, const Eigen::VectorXf& action) { scene->robot().SetAction(action); }
  /// Before physics substep s of n (1-based) of a control period, and of the settling period after
  /// BuildScene. Default: Robot::ApplySubstep. A task that drives its bodies by forces applies them here
  /// (Bullet clears applied forces after every physics step).
  virtual void ApplySubstep(Scene* scene, int s, int n) { scene->robot().ApplySubstep(s, n); }
  /// Whether the episode should end early (default: never; episodes run their step budget unless the
  /// Env is told to stop on success).
  virtual bool Failed(const Scene& /*scene*/, std::string* /*why*/) const { return false; }
  virtual std::unique_ptr<Expert> MakeExpert() const = 0;

  /// The resolved randomization range `name` (declared in the class's TaskSpec).
  const RangeConfig& range(const std::string& name) const { return config_.randomization.at(name); }
  /// A uniform sample of range `name` (one value per dimension).
  std::vector<double> Sample(const std::string& name, Rng* rng) const;
  double success_param(const std::string& name) const { return config_.success.at(name); }
  /// The object called `name` from the config; throws if the YAML lacks it.
  const ObjectConfig& object(const std::string& name) const;

 private:
  TaskConfig config_;
};

}  // namespace difftop
