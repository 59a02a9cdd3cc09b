#include "envs/world.h"

#include <stdexcept>

#include "core/errors.h"

namespace difftop {

Eigen::Isometry3d ToEigen(const btTransform& X) {
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  const btMatrix3x3& R = X.getBasis();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out.linear()(i, j) = R[i][j];
    out.translation()[i] = X.getOrigin()[i];
  }
  return out;
}

btTransform ToBullet(const Eigen::Isometry3d& X) {
  const Eigen::Matrix3d& R = X.linear();
  return btTransform(btMatrix3x3(R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2)),
                     btVector3(X.translation().x(), X.translation().y(), X.translation().z()));
}

World::World(const PhysicsConfig& config) : config_(config), dt_(1.0 / config.physics_hz) {
  collision_config_ = std::make_unique<btDefaultCollisionConfiguration>();
  dispatcher_ = std::make_unique<btCollisionDispatcher>(collision_config_.get());
  broadphase_ = std::make_unique<btDbvtBroadphase>();
  solver_ = std::make_unique<btMultiBodyConstraintSolver>();
  world_ = std::make_unique<btMultiBodyDynamicsWorld>(dispatcher_.get(), broadphase_.get(), solver_.get(),
                                                      collision_config_.get());
  world_->setGravity(btVector3(0, 0, -config.gravity_mps2));
  btContactSolverInfo& info = world_->getSolverInfo();
  info.m_numIterations = config.solver_iterations;
  info.m_timeStep = dt_;
  info.m_splitImpulse = 1;
  info.m_solverMode &= ~SOLVER_RANDMIZE_ORDER;  // fixed constraint order: determinism
}

World::~World() {
  for (auto& c : constraints_) world_->removeConstraint(c.get());
  for (auto& c : mb_constraints_) world_->removeMultiBodyConstraint(c.get());
  for (auto& b : bodies_) world_->removeRigidBody(b.get());
  for (auto& c : colliders_) world_->removeCollisionObject(c.get());
  for (auto& m : multibodies_) world_->removeMultiBody(m.get());
}

int World::AddRigidBody(const std::string& name, const ShapeConfig& shape, const BodyProperties& props,
                        const btTransform& X_WO, const Eigen::Vector4f& rgba, const std::string& texture) {
  const bool dynamic = props.mass_kg > 0.0;
  if (dynamic && !props.collision) {
    throw std::invalid_argument("World::AddRigidBody: '" + name + "' is dynamic but has collision disabled");
  }
  std::unique_ptr<CollisionGeometry> geometry = MakeCollisionShape(shape, dynamic);
  btVector3 inertia(0, 0, 0);
  if (dynamic) geometry->shape->calculateLocalInertia(props.mass_kg, inertia);
  btRigidBody::btRigidBodyConstructionInfo info(props.mass_kg, nullptr, geometry->shape.get(), inertia);
  info.m_startWorldTransform = X_WO;
  info.m_friction = props.friction;
  info.m_rollingFriction = props.rolling_friction;
  info.m_spinningFriction = props.spinning_friction;
  info.m_restitution = props.restitution;
  info.m_linearDamping = props.linear_damping;
  info.m_angularDamping = props.angular_damping;
  auto body = std::make_unique<btRigidBody>(info);
  if (dynamic) body->setActivationState(DISABLE_DEACTIVATION);  // sleeping would hide motion from tests
  const int index = static_cast<int>(bodies_.size());
  body->setUserIndex(index);
  if (props.collision) {
    world_->addRigidBody(body.get());
  } else {
    // Group and mask 0: the broadphase pairs it with nothing and ray tests skip it.
    body->setCollisionFlags(body->getCollisionFlags() | btCollisionObject::CF_NO_CONTACT_RESPONSE);
    world_->addRigidBody(body.get(), /*group=*/0, /*mask=*/0);
  }
  Visual v;
  v.name = name;
  v.shape = shape;
  v.rgba = rgba;
  v.texture = texture;
  v.rigid = body.get();
  const int seg = AddVisual(std::move(v));
  body->setUserIndex2(seg);
  shapes_.push_back(std::move(geometry));
  bodies_.push_back(std::move(body));
  body_names_.push_back(name);
  return index;
}

int World::FindRigidBody(const std::string& name) const {
  for (std::size_t i = 0; i < body_names_.size(); ++i) {
    if (body_names_[i] == name) return static_cast<int>(i);
  }
  return -1;
}

btMultiBody* World::AddMultiBody(std::unique_ptr<btMultiBody> body,
                                 std::vector<std::unique_ptr<btMultiBodyLinkCollider>> colliders,
                                 std::vector<std::unique_ptr<CollisionGeometry>> shapes, bool collision) {
  world_->addMultiBody(body.get());
  for (auto& c : colliders) {
    const int filter_group = collision ? static_cast<int>(btBroadphaseProxy::DefaultFilter) : 0;
    const int filter_mask = collision ? static_cast<int>(btBroadphaseProxy::AllFilter) : 0;
    if (!collision) c->setCollisionFlags(c->getCollisionFlags() | btCollisionObject::CF_NO_CONTACT_RESPONSE);
    world_->addCollisionObject(c.get(), filter_group, filter_mask);
    colliders_.push_back(std::move(c));
  }
  for (auto& s : shapes) shapes_.push_back(std::move(s));
  multibodies_.push_back(std::move(body));
  return multibodies_.back().get();
}

btMultiBodyConstraint* World::AddMultiBodyConstraint(std::unique_ptr<btMultiBodyConstraint> c) {
  world_->addMultiBodyConstraint(c.get());
  mb_constraints_.push_back(std::move(c));
  return mb_constraints_.back().get();
}

btTypedConstraint* World::AddConstraint(std::unique_ptr<btTypedConstraint> c) {
  world_->addConstraint(c.get(), /*disableCollisionsBetweenLinkedBodies=*/true);
  constraints_.push_back(std::move(c));
  return constraints_.back().get();
}

int World::AddVisual(Visual visual) {
  const int id = static_cast<int>(visuals_.size());
  visual.segmentation_id = id;
  visuals_.push_back(std::move(visual));
  return id;
}

btTransform World::VisualPose(int i) const {
  const Visual& v = visuals_[i];
  btTransform X_WB = btTransform::getIdentity();
  if (v.rigid != nullptr) {
    X_WB = v.rigid->getWorldTransform();
  } else if (v.multibody != nullptr) {
    X_WB = v.link < 0 ? v.multibody->getBaseWorldTransform()
                      : v.multibody->getLink(v.link).m_collider->getWorldTransform();
  }
  return X_WB * v.X_BV;
}

void World::Step() {
  // maxSubSteps = 0: exactly one step of dt_, no interpolation.
  world_->stepSimulation(dt_, /*maxSubSteps=*/0);
  ++steps_;
}

Eigen::VectorXd World::FlatState() const {
  std::vector<double> s;
  auto push = [&s](const btVector3& v) {
    for (int i = 0; i < 3; ++i) s.push_back(v[i]);
  };
  auto push_q = [&s](const btQuaternion& q) {
    for (int i = 0; i < 4; ++i) s.push_back(q[i]);
  };
  for (const auto& b : bodies_) {
    const btTransform& X = b->getWorldTransform();
    push(X.getOrigin());
    push_q(X.getRotation());
    push(b->getLinearVelocity());
    push(b->getAngularVelocity());
  }
  for (const auto& m : multibodies_) {
    push(m->getBasePos());
    push_q(m->getWorldToBaseRot());
    push(m->getBaseVel());
    push(m->getBaseOmega());
    for (int j = 0; j < m->getNumLinks(); ++j) {
      s.push_back(m->getJointPos(j));
      s.push_back(m->getJointVel(j));
    }
  }
  return Eigen::Map<Eigen::VectorXd>(s.data(), static_cast<Eigen::Index>(s.size()));
}

}  // namespace difftop
