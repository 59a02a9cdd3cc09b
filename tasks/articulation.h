#pragma once
/// Articulations that a task builds itself: the actuated bodies of tasks without the gripper (robot kind
/// `none`: cartpole_swingup's cart and pole, reacher_easy's arm). The task sets up a Featherstone
/// btMultiBody (links, joints, joint positions) and hands it to AddArticulation with the links' visuals;
/// each link gets a collider that takes part in no contact (the control tasks, like DeepMind Control's,
/// have contacts disabled) but carries the link's pose for rendering, segmentation and point clouds.

#include <memory>
#include <string>
#include <vector>

#include "envs/task_config.h"
#include "envs/world.h"

namespace difftop {

/// A visual of link `link` (-1: the base): the geometry and colour of the object `object` of the task's
/// config, at pose X_LV in the link's centre-of-mass frame.
struct LinkVisual {
  int link = 0;
  const ObjectConfig* object = nullptr;
  Eigen::Isometry3d X_LV = Eigen::Isometry3d::Identity();
};

/// Adds `body` to `world` (its links' world transforms computed from the joint positions already set),
/// one contact-free collider per link (shaped as the link's first visual), and the visuals, named after
/// their objects. Returns the body, owned by the world.
btMultiBody* AddArticulation(World* world, std::unique_ptr<btMultiBody> body, const std::vector<LinkVisual>& visuals);

/// The principal moments of inertia of `object`'s geometry with its mass_kg (Bullet's shape inertia).
btVector3 ObjectInertia(const ObjectConfig& object);

/// Adds a joint torque (a force on a prismatic joint) of `effort` minus viscous damping `damping * q_dot`
/// to joint `link` of `body`, for the next physics step (Bullet clears applied forces after each step).
void ApplyJointEffort(btMultiBody* body, int link, double effort, double damping);

}  // namespace difftop
