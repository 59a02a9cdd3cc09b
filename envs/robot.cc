#include "envs/robot.h"

#include <BulletDynamics/Featherstone/btMultiBodyFixedConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyGearConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointMotor.h>

#include <cmath>

namespace difftop {
namespace {

btVector3 ToBt(const std::array<double, 3>& v) { return btVector3(v[0], v[1], v[2]); }

Eigen::Vector4f Rgba(const std::array<double, 4>& c) {
  return Eigen::Vector4f(static_cast<float>(c[0]), static_cast<float>(c[1]), static_cast<float>(c[2]),
                         static_cast<float>(c[3]));
}

ShapeConfig BoxShape(const btVector3& size) {
  ShapeConfig s;
  s.shape = "box";
  s.size_m = {size.x(), size.y(), size.z()};
  return s;
}

constexpr double kTipBelowTcpM = 0.012;  // fingertips are this far below the TCP
constexpr double kFingerCouplingErp = 0.2;       // per physics step, of the fingers' position mismatch
constexpr double kFingerCouplingForceN = 200.0;  // most force the finger linkage transmits

}  // namespace

Robot::Robot(const RobotConfig& config, World* world) : config_(config), world_(world) {
  target_pos_ = Eigen::Vector3d(config.home_position_m[0], config.home_position_m[1], config.home_position_m[2]);
  prev_target_pos_ = target_pos_;
  target_yaw_ = prev_target_yaw_ = config.home_yaw_rad;
  gripper_command_ = config.kind == "gripper" ? config.home_gripper : 0.0;
  if (config.kind == "gripper") {
    BuildGripper();
  } else if (config.kind == "pusher") {
    BuildPusher();
  } else {
    return;  // kind none: no body, an inert controller (robot.h)
  }
  ApplySubstep(1, 1);
}

void Robot::BuildGripper() {
  const btVector3 palm = ToBt(config_.palm_size_m);
  const btVector3 finger = ToBt(config_.finger_size_m);
  const double finger_drop = 0.5 * palm.z() + 0.5 * finger.z();  // palm centre to finger centre, along -z
  tcp_in_base_ = btVector3(0, 0, -(0.5 * palm.z() + finger.z() - kTipBelowTcpM));

  std::vector<std::unique_ptr<CollisionGeometry>> shapes;
  auto palm_shape = MakeCollisionShape(BoxShape(palm), true);
  btVector3 palm_inertia;
  palm_shape->shape->calculateLocalInertia(config_.palm_mass_kg, palm_inertia);
  auto finger_shape = MakeCollisionShape(BoxShape(finger), true);
  btVector3 finger_inertia;
  finger_shape->shape->calculateLocalInertia(config_.finger_mass_kg, finger_inertia);

  auto mb = std::make_unique<btMultiBody>(2, config_.palm_mass_kg, palm_inertia, /*fixedBase=*/false,
                                          /*canSleep=*/false);
  for (int i = 0; i < 2; ++i) {
    const double side = i == 0 ? 1.0 : -1.0;
    mb->setupPrismatic(i, config_.finger_mass_kg, finger_inertia, -1, btQuaternion::getIdentity(),
                       btVector3(0, side, 0), btVector3(0, side * 0.5 * finger.y(), -finger_drop),
                       btVector3(0, 0, 0), /*disableParentCollision=*/true);
  }
  mb->finalizeMultiDof();
  mb->setHasSelfCollision(false);
  mb->setLinearDamping(0.05);
  mb->setAngularDamping(0.05);
  const btQuaternion q_home(btVector3(0, 0, 1), config_.home_yaw_rad);
  const btTransform X_WT(q_home, btVector3(target_pos_.x(), target_pos_.y(), target_pos_.z()));
  const btTransform X_WBase = X_WT * btTransform(btQuaternion::getIdentity(), -tcp_in_base_);
  mb->setBaseWorldTransform(X_WBase);
  const double q_open = config_.finger_travel_m * 0.5 * (1.0 - gripper_command_);
  for (int i = 0; i < 2; ++i) mb->setJointPos(i, q_open);

  std::vector<std::unique_ptr<btMultiBodyLinkCollider>> colliders;
  auto base_collider = std::make_unique<btMultiBodyLinkCollider>(mb.get(), -1);
  base_collider->setCollisionShape(palm_shape->shape.get());
  base_collider->setFriction(config_.friction);
  base_collider->setWorldTransform(X_WBase);
  mb->setBaseCollider(base_collider.get());
  colliders.push_back(std::move(base_collider));
  for (int i = 0; i < 2; ++i) {
    auto c = std::make_unique<btMultiBodyLinkCollider>(mb.get(), i);
    c->setCollisionShape(finger_shape->shape.get());
    c->setFriction(config_.friction);
    c->setRollingFriction(0.001);
    c->setSpinningFriction(0.002);
    mb->getLink(i).m_collider = c.get();
    finger_colliders_.push_back(c.get());
    colliders.push_back(std::move(c));
  }
  {
    btAlignedObjectArray<btQuaternion> scratch_q;
    btAlignedObjectArray<btVector3> scratch_m;
    mb->forwardKinematics(scratch_q, scratch_m);
    mb->updateCollisionObjectWorldTransforms(scratch_q, scratch_m);
  }
  shapes.push_back(std::move(palm_shape));
  shapes.push_back(std::move(finger_shape));
  body_ = world_->AddMultiBody(std::move(mb), std::move(colliders), std::move(shapes));

  // Visuals: palm and both fingers.
  Visual palm_visual;
  palm_visual.name = "gripper_palm";
  palm_visual.shape = BoxShape(palm);
  palm_visual.rgba = Rgba(config_.rgba);
  palm_visual.multibody = body_;
  palm_visual.link = -1;
  // Colliders carry their visual's segmentation id (user index 2), as rigid bodies do.
  body_->getBaseCollider()->setUserIndex2(world_->AddVisual(palm_visual));
  for (int i = 0; i < 2; ++i) {
    Visual v;
    v.name = i == 0 ? "gripper_finger_left" : "gripper_finger_right";
    v.shape = BoxShape(finger);
    v.rgba = Rgba(config_.finger_rgba);
    v.multibody = body_;
    v.link = i;
    body_->getLink(i).m_collider->setUserIndex2(world_->AddVisual(v));
  }
  for (int i = 0; i < 2; ++i) {
    const double dt = world_->dt();
    world_->AddMultiBodyConstraint(
        std::make_unique<btMultiBodyJointLimitConstraint>(body_, i, 0.0, config_.finger_travel_m));
    auto motor = std::make_unique<btMultiBodyJointMotor>(body_, i, 0, 0.0, config_.finger_force_n * dt);
    motor->setRhsClamp(config_.finger_speed_mps);
    finger_motors_.push_back(static_cast<btMultiBodyJointMotor*>(world_->AddMultiBodyConstraint(std::move(motor))));
  }
  // Couple the fingers like the linkage of a real parallel gripper: q0 = q1. Without it the pair has no
  // common-mode stiffness while both motors squeeze at their force limit, so a held object slides
  // along the finger axis whenever the palm accelerates.
  auto gear =
      std::make_unique<btMultiBodyGearConstraint>(body_, 0, body_, 1, btVector3(0, 0, 0), btVector3(0, 0, 0),
                                                  btMatrix3x3::getIdentity(), btMatrix3x3::getIdentity());
  gear->setGearRatio(-1.0);
  gear->setErp(kFingerCouplingErp);
  gear->setMaxAppliedImpulse(kFingerCouplingForceN * world_->dt());
  world_->AddMultiBodyConstraint(std::move(gear));
  auto weld = std::make_unique<btMultiBodyFixedConstraint>(body_, -1, static_cast<btRigidBody*>(nullptr),
                                                           tcp_in_base_, X_WT.getOrigin(), btMatrix3x3::getIdentity(),
                                                           X_WT.getBasis());
  weld->setMaxAppliedImpulse(config_.max_force_n * world_->dt());
  weld_ = static_cast<btMultiBodyFixedConstraint*>(world_->AddMultiBodyConstraint(std::move(weld)));
}

void Robot::BuildPusher() {
  ShapeConfig rod;
  rod.shape = "cylinder";
  rod.radius_m = config_.pusher_radius_m;
  rod.height_m = config_.pusher_height_m;
  tcp_in_base_ = btVector3(0, 0, -0.5 * config_.pusher_height_m);
  auto shape = MakeCollisionShape(rod, true);
  btVector3 inertia;
  shape->shape->calculateLocalInertia(config_.pusher_mass_kg, inertia);
  auto mb = std::make_unique<btMultiBody>(0, config_.pusher_mass_kg, inertia, false, false);
  mb->finalizeMultiDof();
  mb->setLinearDamping(0.05);
  mb->setAngularDamping(0.05);
  const btTransform X_WT(btQuaternion(btVector3(0, 0, 1), config_.home_yaw_rad),
                         btVector3(target_pos_.x(), target_pos_.y(), target_pos_.z()));
  const btTransform X_WBase = X_WT * btTransform(btQuaternion::getIdentity(), -tcp_in_base_);
  mb->setBaseWorldTransform(X_WBase);
  auto collider = std::make_unique<btMultiBodyLinkCollider>(mb.get(), -1);
  collider->setCollisionShape(shape->shape.get());
  collider->setFriction(config_.friction);
  collider->setWorldTransform(X_WBase);
  mb->setBaseCollider(collider.get());
  std::vector<std::unique_ptr<btMultiBodyLinkCollider>> colliders;
  colliders.push_back(std::move(collider));
  std::vector<std::unique_ptr<CollisionGeometry>> shapes;
  shapes.push_back(std::move(shape));
  body_ = world_->AddMultiBody(std::move(mb), std::move(colliders), std::move(shapes));
  Visual v;
  v.name = "pusher";
  v.shape = rod;
  v.rgba = Rgba(config_.rgba);
  v.multibody = body_;
  body_->getBaseCollider()->setUserIndex2(world_->AddVisual(v));
  auto weld = std::make_unique<btMultiBodyFixedConstraint>(body_, -1, static_cast<btRigidBody*>(nullptr),
                                                           tcp_in_base_, X_WT.getOrigin(), btMatrix3x3::getIdentity(),
                                                           X_WT.getBasis());
  weld->setMaxAppliedImpulse(config_.max_force_n * world_->dt());
  weld_ = static_cast<btMultiBodyFixedConstraint*>(world_->AddMultiBodyConstraint(std::move(weld)));
}

void Robot::SetAction(const Eigen::VectorXf& action) {
  if (action.size() != config_.action_dim()) {
    throw std::invalid_argument("Robot::SetAction: expected an action of " + std::to_string(config_.action_dim()) +
                                " values, got " + std::to_string(action.size()));
  }
  if (body_ == nullptr) return;  // kind none: the task applies its actions (Task::ApplyAction)
  prev_target_pos_ = target_pos_;
  prev_target_yaw_ = target_yaw_;
  Eigen::Vector3d delta = Eigen::Vector3d::Zero();
  double dyaw = 0.0;
  for (int i = 0; i < action.size(); ++i) {
    // NaN actions are treated as 0 (no motion) rather than poisoning the simulation.
    const double a = std::isfinite(action[i]) ? std::clamp(static_cast<double>(action[i]), -1.0, 1.0) : 0.0;
    const std::string& c = config_.actions[i];
    const int axis = RobotConfig::PositionAxis(c);
    if (axis >= 0 && config_.absolute_positions()) {
      const double step = config_.PositionOfAction(axis, a) - target_pos_[axis];
      delta[axis] = std::clamp(step, -config_.max_delta_pos_m, config_.max_delta_pos_m);
    } else if (axis >= 0) {
      delta[axis] = a * config_.max_delta_pos_m;
    }
    if (c == "yaw") dyaw = a * config_.max_delta_yaw_rad;
    if (c == "gripper") gripper_command_ = a;
  }
  Eigen::Vector3d target = target_pos_ + delta;
  for (int i = 0; i < 3; ++i) target[i] = std::clamp(target[i], config_.workspace_min_m[i], config_.workspace_max_m[i]);
  const Eigen::Vector3d actual = X_WG().translation();
  const Eigen::Vector3d lead = target - actual;
  if (lead.norm() > config_.max_target_lead_m) target = actual + lead * (config_.max_target_lead_m / lead.norm());
  target_pos_ = target;
  target_yaw_ += dyaw;
}

void Robot::ApplySubstep(int s, int n) {
  if (weld_ == nullptr) return;  // kind none
  const double alpha = static_cast<double>(s) / n;
  const Eigen::Vector3d p = prev_target_pos_ + alpha * (target_pos_ - prev_target_pos_);
  const double yaw = prev_target_yaw_ + alpha * (target_yaw_ - prev_target_yaw_);
  weld_->setPivotInB(btVector3(p.x(), p.y(), p.z()));
  weld_->setFrameInB(btMatrix3x3(btQuaternion(btVector3(0, 0, 1), yaw)));
  if (!finger_motors_.empty()) {
    const double q_target = config_.finger_travel_m * 0.5 * (1.0 - gripper_command_);
    for (btMultiBodyJointMotor* m : finger_motors_) {
      m->setPositionTarget(q_target, 0.2);
      m->setVelocityTarget(0.0, 1.0);
    }
  }
}

void Robot::ResetPose(const Eigen::Vector3d& p_WG, double yaw) {
  Eigen::Vector3d p = p_WG;
  for (int i = 0; i < 3; ++i) p[i] = std::clamp(p[i], config_.workspace_min_m[i], config_.workspace_max_m[i]);
  target_pos_ = prev_target_pos_ = p;
  target_yaw_ = prev_target_yaw_ = yaw;
  if (body_ == nullptr) return;  // kind none
  const btTransform X_WT(btQuaternion(btVector3(0, 0, 1), yaw), btVector3(p.x(), p.y(), p.z()));
  body_->setBaseWorldTransform(X_WT * btTransform(btQuaternion::getIdentity(), -tcp_in_base_));
  body_->setBaseVel(btVector3(0, 0, 0));
  body_->setBaseOmega(btVector3(0, 0, 0));
  for (int i = 0; i < body_->getNumLinks(); ++i) body_->setJointVel(i, 0.0);
  btAlignedObjectArray<btQuaternion> scratch_q;
  btAlignedObjectArray<btVector3> scratch_m;
  body_->forwardKinematics(scratch_q, scratch_m);
  body_->updateCollisionObjectWorldTransforms(scratch_q, scratch_m);
  ApplySubstep(1, 1);
}

Eigen::Isometry3d Robot::X_WG() const {
  if (body_ == nullptr) {  // kind none: a fixed virtual TCP at the home pose
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    const std::array<double, 3>& home = config_.home_position_m;
    X.translation() = Eigen::Vector3d(home[0], home[1], home[2]);
    X.linear() = Eigen::AngleAxisd(config_.home_yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    return X;
  }
  const btTransform X_WBase = body_->getBaseWorldTransform();
  return ToEigen(X_WBase * btTransform(btQuaternion::getIdentity(), tcp_in_base_));
}

double Robot::yaw() const {
  const Eigen::Matrix3d R = X_WG().linear();
  return std::atan2(R(1, 0), R(0, 0));
}

double Robot::finger_opening() const {
  if (finger_motors_.empty()) return 0.0;
  return body_->getJointPos(0) + body_->getJointPos(1);
}

Eigen::Isometry3d Robot::X_WB() const {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(config_.base_position_m[0], config_.base_position_m[1], config_.base_position_m[2]);
  X.linear() = Eigen::AngleAxisd(config_.base_yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return X;
}

Eigen::VectorXf Robot::Proprio() const {
  Eigen::VectorXf p(kProprioDim);
  const Eigen::Vector3d t = X_WG().translation();
  const double y = yaw();
  p << static_cast<float>(t.x()), static_cast<float>(t.y()), static_cast<float>(t.z()),
      static_cast<float>(std::sin(y)), static_cast<float>(std::cos(y)), static_cast<float>(finger_opening());
  return p;
}

Eigen::VectorXd Robot::ControllerState() const {
  Eigen::VectorXd s(9);
  s << target_pos_, prev_target_pos_, target_yaw_, prev_target_yaw_, gripper_command_;
  return s;
}

}  // namespace difftop
