#pragma once
/// The Bullet world of one episode: a btMultiBodyDynamicsWorld at a fixed physics rate with fixed solver
/// iterations, the scene's rigid bodies, and the robot's multibody. A World is built fresh for every
/// episode (Env::Reset), so the same seed and actions give bit-identical states: nothing (contact
/// caches, solver warm starts, broadphase pair order) survives from a previous episode.
///
/// Units are SI (metres, kilograms, seconds, newtons). Physics runs in double precision (Bullet's
/// float64 build). Not thread-safe; one World per thread.

#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>
#include <btBulletDynamicsCommon.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <memory>
#include <string>
#include <vector>

#include "core/limits.h"
#include "core/yaml_io.h"
#include "envs/shapes.h"

namespace difftop {

struct PhysicsConfig {
  double physics_hz = 240.0;   // fixed physics step 1 / physics_hz
  int solver_iterations = 50;  // sequential-impulse iterations per step (fixed)
  double gravity_mps2 = 9.81;  // along -z
  template <class A>
  void Serialize(A* a) {
    a->Visit("physics_hz", &physics_hz, Constraint::Range(30.0, 10000.0));
    a->Visit("solver_iterations", &solver_iterations, Constraint::Range(1, 1000));
    a->Visit("gravity_mps2", &gravity_mps2, Constraint::Range(0.0, limits::kMaxGravity));
  }
};

/// How a body looks: geometry (the same ShapeConfig as its collision shape), colour, optional texture.
struct Visual {
  std::string name;
  ShapeConfig shape;
  Eigen::Vector4f rgba = Eigen::Vector4f(0.7f, 0.7f, 0.7f, 1.0f);
  std::string texture;  // path relative to assets/ (empty: none)
  int segmentation_id = -1;
  // Where the pose comes from: a rigid body, or a multibody link (-1 = base).
  btRigidBody* rigid = nullptr;
  btMultiBody* multibody = nullptr;
  int link = -1;
  btTransform X_BV = btTransform::getIdentity();  // visual frame in the body frame
};

/// Physical properties of a rigid body.
struct BodyProperties {
  double mass_kg = 0.0;  // 0 = static
  double friction = 0.8;
  double rolling_friction = 0.0;
  double spinning_friction = 0.0;
  double restitution = 0.0;
  double linear_damping = 0.0;
  double angular_damping = 0.0;
  bool collision = true;  // false: static visual-only body, outside every collision pair and ray test
};

class World {
 public:
  explicit World(const PhysicsConfig& config);
  ~World();
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  /// Adds a rigid body with the given shape at pose X_WO; returns its index. The body is also a visual
  /// with segmentation id = its visual index. A body with props.collision == false must be static
  /// (throws std::invalid_argument otherwise); it joins no broadphase pair and no ray test.
  int AddRigidBody(const std::string& name, const ShapeConfig& shape, const BodyProperties& props,
                   const btTransform& X_WO, const Eigen::Vector4f& rgba, const std::string& texture = "");
  btRigidBody* rigid_body(int index) const { return bodies_[index].get(); }
  int num_rigid_bodies() const { return static_cast<int>(bodies_.size()); }
  /// Index of the rigid body called `name`, or -1.
  int FindRigidBody(const std::string& name) const;
  const std::string& rigid_body_name(int index) const { return body_names_[index]; }

  /// Takes ownership of a multibody (already set up, links finalized) and adds it with its colliders.
  /// collision == false: its colliders (kept for the link poses that visuals read) join no broadphase
  /// pair and no ray test, like a rigid body with BodyProperties::collision false.
  btMultiBody* AddMultiBody(std::unique_ptr<btMultiBody> body,
                            std::vector<std::unique_ptr<btMultiBodyLinkCollider>> colliders,
                            std::vector<std::unique_ptr<CollisionGeometry>> shapes, bool collision = true);
  /// Takes ownership of a constraint and adds it.
  btMultiBodyConstraint* AddMultiBodyConstraint(std::unique_ptr<btMultiBodyConstraint> c);
  btTypedConstraint* AddConstraint(std::unique_ptr<btTypedConstraint> c);
  /// Registers a visual (robot parts add theirs); returns its segmentation id.
  int AddVisual(Visual visual);
  const std::vector<Visual>& visuals() const { return visuals_; }
  /// Current pose of visual i in world.
  btTransform VisualPose(int i) const;

  /// One physics step of exactly 1 / physics_hz seconds.
  void Step();
  double dt() const { return dt_; }
  int64_t steps() const { return steps_; }

  btMultiBodyDynamicsWorld* dynamics() { return world_.get(); }
  const btMultiBodyDynamicsWorld* dynamics() const { return world_.get(); }

  /// Every body's pose and velocity, and every multibody joint's position and velocity, in a fixed
  /// order: the quantity the determinism tests compare bit for bit.
  Eigen::VectorXd FlatState() const;

 private:
  PhysicsConfig config_;
  double dt_;
  int64_t steps_ = 0;
  std::unique_ptr<btDefaultCollisionConfiguration> collision_config_;
  std::unique_ptr<btCollisionDispatcher> dispatcher_;
  std::unique_ptr<btBroadphaseInterface> broadphase_;
  std::unique_ptr<btMultiBodyConstraintSolver> solver_;
  std::unique_ptr<btMultiBodyDynamicsWorld> world_;
  std::vector<std::unique_ptr<CollisionGeometry>> shapes_;
  std::vector<std::unique_ptr<btRigidBody>> bodies_;
  std::vector<std::string> body_names_;
  std::vector<std::unique_ptr<btMultiBody>> multibodies_;
  std::vector<std::unique_ptr<btMultiBodyLinkCollider>> colliders_;
  std::vector<std::unique_ptr<btMultiBodyConstraint>> mb_constraints_;
  std::vector<std::unique_ptr<btTypedConstraint>> constraints_;
  std::vector<Visual> visuals_;
};

Eigen::Isometry3d ToEigen(const btTransform& X);
btTransform ToBullet(const Eigen::Isometry3d& X);
inline Eigen::Vector3d ToEigen(const btVector3& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace difftop
