#pragma once
/// The simulated scene of one episode: the Bullet world, the robot and the task's objects by name.
/// Built fresh by Env::Reset; tasks and experts read privileged state from it.

#include <Eigen/Geometry>
#include <map>
#include <memory>
#include <string>

#include "envs/robot.h"
#include "envs/task_config.h"
#include "envs/world.h"

namespace difftop {

class Scene {
 public:
  /// Creates the world (physics settings from the config) and the robot at its home pose.
  explicit Scene(const TaskConfig& config);

  World& world() { return *world_; }
  const World& world() const { return *world_; }
  Robot& robot() { return *robot_; }
  const Robot& robot() const { return *robot_; }
  const TaskConfig& config() const { return config_; }

  /// Adds `object` (its geometry possibly changed by the task) at pose X_WO; returns the body.
  btRigidBody* AddObject(const ObjectConfig& object, const Eigen::Isometry3d& X_WO);
  /// Adds the object at its nominal pose from the config.
  btRigidBody* AddObject(const ObjectConfig& object);
  /// Attaches `child` to its JointConfig's parent with a prismatic joint (with Coulomb friction).
  void AddJoint(const ObjectConfig& child);
  /// The rigid body called `name`; throws std::out_of_range if there is none.
  btRigidBody* body(const std::string& name) const;
  bool has_body(const std::string& name) const { return bodies_.count(name) > 0; }
  Eigen::Isometry3d X_WO(const std::string& name) const;
  /// Position of a prismatic joint (metres from the child's nominal pose along the axis).
  double JointPosition(const std::string& child) const;
  /// True when a robot finger (or the pusher) touches body `name`.
  bool RobotTouches(const std::string& name) const;
  /// How many of the gripper's fingers touch body `name` (0, 1 or 2; 0 without fingers). Both: a grasp.
  int FingersTouching(const std::string& name) const;
  /// True when bodies a and b are in contact.
  bool InContact(const std::string& a, const std::string& b) const;

 private:
  struct Joint {
    std::string child, parent;
    Eigen::Vector3d axis_P;
    Eigen::Isometry3d X_PC0;  // child's nominal pose in the parent frame
    btTypedConstraint* constraint;
  };
  TaskConfig config_;
  std::unique_ptr<World> world_;
  std::unique_ptr<Robot> robot_;
  std::map<std::string, btRigidBody*> bodies_;
  std::map<std::string, Joint> joints_;
};

}  // namespace difftop
