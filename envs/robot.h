#pragma once
/// The robot: a floating parallel-jaw gripper or a pusher tool, and the controller that turns
/// normalized actions into motion; or none (kind `none`) for tasks that actuate their own bodies (the
/// control tasks: a cart-pole's cart, a planar arm's joints; Task::ApplyAction).
///
/// Frames. W: world (table top at z = 0, z up). G: the tool-centre point (TCP) frame: for the gripper
/// the point midway between the fingertips, for the pusher the centre of the pusher's bottom face; z up,
/// so the gripper approaches along -z; x is the palm's long side, fingers close along y. The robot is
/// a Bullet multibody (Featherstone) whose floating base (the palm, or the pusher rod) is pulled towards
/// a target pose X_WT by a force-limited fixed constraint (max_force_n), like a motion-capture weld. The
/// gripper's two fingers are prismatic links (along +y and -y) driven by force-limited position motors
/// (finger_force_n), so a closed gripper squeezes what it holds with at most that force; a gear
/// constraint couples them (equal positions, like a parallel gripper's linkage), so they stay symmetric
/// about the TCP and a held object does not slide along the finger axis when the palm accelerates.
///
/// Actions (Controller). An action is a vector in [-1, 1]^na (values outside are clipped) whose
/// components are named by RobotConfig::actions, a subset of, in this order:
///   x, y, z   target position change, times max_delta_pos_m (metres per control step)
///   yaw       target yaw change, times max_delta_yaw_rad (radians per control step)
///   gripper   absolute finger command: -1 fully open, +1 closed (squeezing)
/// The target is integrated from the previous target, clamped to the workspace box, and kept within
/// max_target_lead_m of the actual TCP (no wind-up when blocked). Over one control period the target is
/// interpolated linearly across the physics substeps.
/// With `position_actions: absolute` the x, y, z components are instead the target position itself, the
/// workspace box mapped onto [-1, 1] (RobotConfig::NormalizedPosition), as in Diffusion Policy's Push-T
/// (the agent's target position): the target moves towards it by at most max_delta_pos_m per component
/// and control step (then the same clamps). A chunk of absolute targets does not drift when executed
/// open loop, where a chunk of steps adds up every step's tracking error. yaw stays a change; the zero
/// action means the workspace centre, so a policy that holds still sends HoldAction.
///
/// Proprioception (Observation::proprio), 6 values: p_WG (3, metres), sin(yaw), cos(yaw), finger
/// opening (metres; 0 for the pusher).
///
/// Kind `none`: no body is built. `actions` then names the task's own action components (any non-empty,
/// duplicate-free names, e.g. [force] or [shoulder, wrist]; the task class checks them), so
/// action_dim() stays the one action dimension everything reads. The controller is inert: SetAction
/// checks the size and changes nothing, the TCP is a fixed virtual frame at the home pose (so the
/// proprioception is constant and point clouds in the `tcp` frame still have a frame), and nothing
/// touches the robot.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "core/limits.h"
#include "core/yaml_io.h"
#include "envs/world.h"

class btMultiBodyFixedConstraint;
class btMultiBodyJointMotor;

namespace difftop {

struct RobotConfig {
  std::string kind = "gripper";  // gripper | pusher | none
  std::vector<std::string> actions = {"x", "y", "z", "yaw", "gripper"};
  double max_delta_pos_m = 0.02;
  /// "delta" or "absolute" (see the header comment). Absent means delta; the key is written to the resolved
  /// config only when set, so the tasks' resolved configs (and the benchmark runner's fingerprints of their
  /// cells) stay what they were before the key existed.
  std::optional<std::string> position_actions;
  double max_delta_yaw_rad = 0.2;
  double max_target_lead_m = 0.05;
  std::array<double, 3> workspace_min_m = {-0.35, -0.35, 0.0};
  std::array<double, 3> workspace_max_m = {0.35, 0.35, 0.4};
  std::array<double, 3> home_position_m = {0.0, 0.0, 0.25};  // initial TCP position
  double home_yaw_rad = 0.0;
  double home_gripper = -1.0;  // initial gripper command (-1 open)
  double max_force_n = 200.0;  // base constraint force limit
  // Gripper geometry.
  std::array<double, 3> palm_size_m = {0.03, 0.14, 0.03};
  std::array<double, 3> finger_size_m = {0.02, 0.012, 0.06};  // x (width), y (thickness), z (length)
  double finger_travel_m = 0.045;  // each finger; max opening 2 * travel
  double finger_force_n = 30.0;
  double finger_speed_mps = 0.25;
  double friction = 1.2;
  double palm_mass_kg = 0.4;
  double finger_mass_kg = 0.05;
  // Pusher geometry.
  double pusher_radius_m = 0.012;
  double pusher_height_m = 0.12;
  double pusher_mass_kg = 0.3;
  // The robot base frame B (for point clouds in "base" frame): where a real arm would be mounted.
  std::array<double, 3> base_position_m = {-0.5, 0.0, 0.0};
  double base_yaw_rad = 0.0;
  std::array<double, 4> rgba = {0.25, 0.27, 0.3, 1.0};
  std::array<double, 4> finger_rgba = {0.85, 0.55, 0.15, 1.0};
  SourceLocation where;  // where the robot map was written (for the task classes' checks)

  template <class A>
  void Serialize(A* a) {
    a->Location(&where);
    a->Visit("kind", &kind, Constraint::OneOf({"gripper", "pusher", "none"}));
    // A robot of kind none names the task's own action components (checked by the task class).
    a->Visit("actions", &actions,
             kind == "none" ? Constraint::NonEmpty() : Constraint::OneOf({"x", "y", "z", "yaw", "gripper"}));
    a->Visit("max_delta_pos_m", &max_delta_pos_m, Constraint::Range(1e-06, limits::kMaxDeltaPos));
    a->Visit("position_actions", &position_actions, Constraint::OneOf({"delta", "absolute"}));
    a->Visit("max_delta_yaw_rad", &max_delta_yaw_rad, Constraint::Range(0.0, limits::kMaxDeltaYaw));
    a->Visit("max_target_lead_m", &max_target_lead_m, Constraint::Range(1e-06, limits::kMaxLength));
    a->Visit("workspace_min_m", &workspace_min_m, Constraint::Range(-limits::kMaxPosition, limits::kMaxPosition));
    a->Visit("workspace_max_m", &workspace_max_m, Constraint::Range(-limits::kMaxPosition, limits::kMaxPosition));
    a->Visit("home_position_m", &home_position_m, Constraint::Range(-limits::kMaxPosition, limits::kMaxPosition));
    a->Visit("home_yaw_rad", &home_yaw_rad, Constraint::Range(-limits::kMaxAngle, limits::kMaxAngle));
    a->Visit("home_gripper", &home_gripper, Constraint::Range(-1.0, 1.0));
    a->Visit("max_force_n", &max_force_n, Constraint::Range(1e-06, limits::kMaxForce));
    a->Visit("palm_size_m", &palm_size_m, Constraint::Range(limits::kMinLength, limits::kMaxLength));
    a->Visit("finger_size_m", &finger_size_m, Constraint::Range(limits::kMinLength, limits::kMaxLength));
    a->Visit("finger_travel_m", &finger_travel_m, Constraint::Range(limits::kMinLength, limits::kMaxLength));
    a->Visit("finger_force_n", &finger_force_n, Constraint::Range(1e-06, limits::kMaxForce));
    a->Visit("finger_speed_mps", &finger_speed_mps, Constraint::Range(1e-06, limits::kMaxSpeed));
    a->Visit("friction", &friction, Constraint::Range(0.0, limits::kMaxFriction));
    a->Visit("palm_mass_kg", &palm_mass_kg, Constraint::Range(1e-06, limits::kMaxMass));
    a->Visit("finger_mass_kg", &finger_mass_kg, Constraint::Range(1e-06, limits::kMaxMass));
    a->Visit("pusher_radius_m", &pusher_radius_m, Constraint::Range(limits::kMinLength, limits::kMaxLength));
    a->Visit("pusher_height_m", &pusher_height_m, Constraint::Range(limits::kMinLength, limits::kMaxLength));
    a->Visit("pusher_mass_kg", &pusher_mass_kg, Constraint::Range(1e-06, limits::kMaxMass));
    a->Visit("base_position_m", &base_position_m, Constraint::Range(-limits::kMaxPosition, limits::kMaxPosition));
    a->Visit("base_yaw_rad", &base_yaw_rad, Constraint::Range(-limits::kMaxAngle, limits::kMaxAngle));
    a->Visit("rgba", &rgba, Constraint::Range(0.0, 1.0));
    a->Visit("finger_rgba", &finger_rgba, Constraint::Range(0.0, 1.0));
    if (kind == "none") {
      bool unique = !actions.empty();
      for (std::size_t i = 0; i < actions.size(); ++i) {
        for (std::size_t j = 0; j < i; ++j) unique = unique && actions[i] != actions[j];
      }
      a->Require(unique, "robot.actions of a robot of kind none must be a non-empty, duplicate-free list of the "
                         "task's action names");
    } else {
      bool ordered = !actions.empty();
      const std::vector<std::string> order = {"x", "y", "z", "yaw", "gripper"};
      std::size_t k = 0;
      for (const std::string& c : actions) {
        while (k < order.size() && order[k] != c) ++k;
        ordered = ordered && k < order.size();
        ++k;
      }
      a->Require(ordered,
                 "robot.actions must be a non-empty, duplicate-free subset of [x, y, z, yaw, gripper] in that order");
    }
    a->Require(kind != "none" || !absolute_positions(),
               "robot.position_actions: absolute needs a robot (kind gripper or pusher)");
    a->Require(kind == "gripper" || std::find(actions.begin(), actions.end(), "gripper") == actions.end(),
               "a pusher has no 'gripper' action");
    bool box_ok = true;
    for (int i = 0; i < 3; ++i) {
      box_ok = box_ok && workspace_min_m[i] < workspace_max_m[i] && home_position_m[i] >= workspace_min_m[i] &&
               home_position_m[i] <= workspace_max_m[i];
    }
    a->Require(box_ok, "need workspace_min_m < workspace_max_m and home_position_m inside that box");
  }
  int action_dim() const { return static_cast<int>(actions.size()); }
  bool absolute_positions() const { return position_actions && *position_actions == "absolute"; }
  /// The position axis an action component moves (0: x, 1: y, 2: z), or -1 for yaw and gripper.
  static int PositionAxis(const std::string& action) {
    return action == "x" ? 0 : action == "y" ? 1 : action == "z" ? 2 : -1;
  }
  /// Position p (metres) along axis i (0: x, 1: y, 2: z) as an absolute position action: the workspace
  /// box [workspace_min_m, workspace_max_m] mapped linearly onto [-1, 1] (not clipped).
  double NormalizedPosition(int i, double p) const {
    return 2.0 * (p - workspace_min_m[i]) / (workspace_max_m[i] - workspace_min_m[i]) - 1.0;
  }
  /// The inverse of NormalizedPosition.
  double PositionOfAction(int i, double a) const {
    return workspace_min_m[i] + 0.5 * (a + 1.0) * (workspace_max_m[i] - workspace_min_m[i]);
  }
  /// The action that keeps the TCP where it is (p_WG, e.g. Observation::proprio's first three values):
  /// zero for delta actions; the normalized p_WG on x, y, z for absolute ones (yaw and gripper 0).
  Eigen::VectorXf HoldAction(const Eigen::Vector3d& p_WG) const {
    Eigen::VectorXf a = Eigen::VectorXf::Zero(action_dim());
    if (!absolute_positions()) return a;
    for (int i = 0; i < action_dim(); ++i) {
      const int axis = PositionAxis(actions[i]);
      if (axis >= 0) a[i] = static_cast<float>(std::clamp(NormalizedPosition(axis, p_WG[axis]), -1.0, 1.0));
    }
    return a;
  }
};

class Robot {
 public:
  static constexpr int kProprioDim = 6;

  /// Builds the robot into `world` at its home pose.
  Robot(const RobotConfig& config, World* world);

  /// Applies the changes of one control step: call before the substeps of a control period.
  /// `action` has config.action_dim() entries.
  void SetAction(const Eigen::VectorXf& action);
  /// Updates the constraint and motors for substep s of n (1-based) of the current control period.
  void ApplySubstep(int s, int n);
  /// Moves the robot at once to TCP position p_WG (clamped to the workspace box) with yaw `yaw`, at rest,
  /// and puts the controller's target there (the gripper command is kept). For a task's BuildScene, to
  /// randomize the start pose before the episode's first step; anything in the way is not pushed aside.
  void ResetPose(const Eigen::Vector3d& p_WG, double yaw);

  /// Current TCP pose in world.
  Eigen::Isometry3d X_WG() const;
  double yaw() const;
  /// Distance between the fingers' inner faces (gripper), metres; 0 for the pusher.
  double finger_opening() const;
  double gripper_command() const { return gripper_command_; }
  Eigen::Vector3d target_position() const { return target_pos_; }
  double target_yaw() const { return target_yaw_; }
  /// The robot base frame B (fixed).
  Eigen::Isometry3d X_WB() const;
  /// Proprioception (see the header comment).
  Eigen::VectorXf Proprio() const;
  /// Controller state (targets), appended to the flat state for determinism checks.
  Eigen::VectorXd ControllerState() const;

  const RobotConfig& config() const { return config_; }
  btMultiBody* body() const { return body_; }  // nullptr for kind none
  /// Whether the robot has a body (false for kind none).
  bool has_body() const { return body_ != nullptr; }
  /// Collision objects of the fingers (for contact queries by tasks and experts); empty for the pusher.
  const std::vector<btCollisionObject*>& finger_colliders() const { return finger_colliders_; }

 private:
  void BuildGripper();
  void BuildPusher();
  void SetTarget(const Eigen::Vector3d& p, double yaw);

  RobotConfig config_;
  World* world_;
  btMultiBody* body_ = nullptr;
  btMultiBodyFixedConstraint* weld_ = nullptr;
  std::vector<btMultiBodyJointMotor*> finger_motors_;
  std::vector<btCollisionObject*> finger_colliders_;
  btVector3 tcp_in_base_;  // TCP position in the base (palm) frame
  Eigen::Vector3d target_pos_, prev_target_pos_;
  double target_yaw_ = 0.0, prev_target_yaw_ = 0.0;
  double gripper_command_ = -1.0;
};

}  // namespace difftop
