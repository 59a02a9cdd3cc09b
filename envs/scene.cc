#include "envs/scene.h"

#include <algorithm>
#include <stdexcept>

#include "core/paths.h"

namespace difftop {
namespace {

Eigen::Isometry3d PoseOf(const ObjectConfig& o) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(o.position_m[0], o.position_m[1], o.position_m[2]);
  X.linear() = (Eigen::AngleAxisd(o.rpy_rad[2], Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(o.rpy_rad[1], Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(o.rpy_rad[0], Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  return X;
}

bool Touching(const btPersistentManifold* m, double tolerance_m) {
  for (int i = 0; i < m->getNumContacts(); ++i) {
    if (m->getContactPoint(i).getDistance() < tolerance_m) return true;
  }
  return false;
}

}  // namespace

Scene::Scene(const TaskConfig& config) : config_(config) {
  world_ = std::make_unique<World>(config.physics);
  robot_ = std::make_unique<Robot>(config.robot, world_.get());
}

btRigidBody* Scene::AddObject(const ObjectConfig& object) { return AddObject(object, PoseOf(object)); }

btRigidBody* Scene::AddObject(const ObjectConfig& object, const Eigen::Isometry3d& X_WO) {
  ShapeConfig geometry = object.geometry;
  if (geometry.source_dir.empty() && !config_.source_file.empty()) geometry.source_dir = DirName(config_.source_file);
  const Eigen::Vector4f rgba(static_cast<float>(object.rgba[0]), static_cast<float>(object.rgba[1]),
                             static_cast<float>(object.rgba[2]), static_cast<float>(object.rgba[3]));
  const int index = world_->AddRigidBody(object.name, geometry, object.properties(), ToBullet(X_WO), rgba, object.texture);
  btRigidBody* body = world_->rigid_body(index);
  bodies_[object.name] = body;
  return body;
}

void Scene::AddJoint(const ObjectConfig& child) {
  if (!child.joint) throw std::invalid_argument("Scene::AddJoint: object '" + child.name + "' has no joint");
  const JointConfig& j = *child.joint;
  btRigidBody* parent = body(j.parent);
  btRigidBody* c = body(child.name);
  const Eigen::Isometry3d X_WP = ToEigen(parent->getWorldTransform());
  const Eigen::Isometry3d X_WC = ToEigen(c->getWorldTransform());
  const Eigen::Isometry3d X_PC = X_WP.inverse() * X_WC;
  const Eigen::Vector3d axis_P = Eigen::Vector3d(j.axis.data()).normalized();
  // The slider moves along the x axis of its frames: build a frame in P whose x is the joint axis,
  // anchored at the child's origin, and the same frame expressed in the child.
  Eigen::Vector3d helper = std::abs(axis_P.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
  Eigen::Matrix3d R;
  R.col(0) = axis_P;
  R.col(1) = helper.cross(axis_P).normalized();
  R.col(2) = axis_P.cross(R.col(1));
  Eigen::Isometry3d X_PF = Eigen::Isometry3d::Identity();
  X_PF.linear() = R;
  X_PF.translation() = X_PC.translation();
  const Eigen::Isometry3d X_CF = X_PC.inverse() * X_PF;
  auto slider = std::make_unique<btSliderConstraint>(*parent, *c, ToBullet(X_PF), ToBullet(X_CF), true);
  slider->setLowerLinLimit(j.lower_m);
  slider->setUpperLinLimit(j.upper_m);
  slider->setLowerAngLimit(0.0);
  slider->setUpperAngLimit(0.0);
  // A motor at zero velocity with a force limit acts as Coulomb friction along the slide.
  slider->setPoweredLinMotor(j.friction_n > 0.0);
  slider->setTargetLinMotorVelocity(0.0);
  slider->setMaxLinMotorForce(j.friction_n);
  Joint joint{child.name, j.parent, axis_P, X_PC, nullptr};
  joint.constraint = world_->AddConstraint(std::move(slider));
  joints_[child.name] = joint;
}

btRigidBody* Scene::body(const std::string& name) const {
  auto it = bodies_.find(name);
  if (it == bodies_.end()) throw std::out_of_range("Scene: no object called '" + name + "'");
  return it->second;
}

Eigen::Isometry3d Scene::X_WO(const std::string& name) const { return ToEigen(body(name)->getWorldTransform()); }

double Scene::JointPosition(const std::string& child) const {
  const Joint& j = joints_.at(child);
  const Eigen::Isometry3d X_PC = X_WO(j.parent).inverse() * X_WO(j.child);
  return j.axis_P.dot(X_PC.translation() - j.X_PC0.translation());
}

bool Scene::RobotTouches(const std::string& name) const {
  const btCollisionObject* target = body(name);
  const btCollisionDispatcher* dispatcher = static_cast<const btCollisionDispatcher*>(world_->dynamics()->getDispatcher());
  for (int i = 0; i < dispatcher->getNumManifolds(); ++i) {
    const btPersistentManifold* m = dispatcher->getManifoldByIndexInternal(i);
    const btCollisionObject* a = m->getBody0();
    const btCollisionObject* b = m->getBody1();
    const btCollisionObject* other = a == target ? b : (b == target ? a : nullptr);
    if (other == nullptr) continue;
    const auto* link = btMultiBodyLinkCollider::upcast(other);
    if (link != nullptr && link->m_multiBody == robot_->body() && Touching(m, 0.002)) return true;
  }
  return false;
}

int Scene::FingersTouching(const std::string& name) const {
  const btCollisionObject* target = body(name);
  const std::vector<btCollisionObject*>& fingers = robot_->finger_colliders();
  std::vector<bool> touching(fingers.size(), false);
  const btCollisionDispatcher* dispatcher = static_cast<const btCollisionDispatcher*>(world_->dynamics()->getDispatcher());
  for (int i = 0; i < dispatcher->getNumManifolds(); ++i) {
    const btPersistentManifold* m = dispatcher->getManifoldByIndexInternal(i);
    const btCollisionObject* a = m->getBody0();
    const btCollisionObject* b = m->getBody1();
    const btCollisionObject* other = a == target ? b : (b == target ? a : nullptr);
    if (other == nullptr) continue;
    for (std::size_t f = 0; f < fingers.size(); ++f) {
      if (other == fingers[f] && Touching(m, 0.002)) touching[f] = true;
    }
  }
  return static_cast<int>(std::count(touching.begin(), touching.end(), true));
}

bool Scene::InContact(const std::string& a_name, const std::string& b_name) const {
  const btCollisionObject* a = body(a_name);
  const btCollisionObject* b = body(b_name);
  const btCollisionDispatcher* dispatcher = static_cast<const btCollisionDispatcher*>(world_->dynamics()->getDispatcher());
  for (int i = 0; i < dispatcher->getNumManifolds(); ++i) {
    const btPersistentManifold* m = dispatcher->getManifoldByIndexInternal(i);
    if (((m->getBody0() == a && m->getBody1() == b) || (m->getBody0() == b && m->getBody1() == a)) && Touching(m, 0.002))
      return true;
  }
  return false;
}

}  // namespace difftop
