#include "tasks/articulation.h"

#include <stdexcept>

namespace difftop {

btMultiBody* AddArticulation(World* world, std::unique_ptr<btMultiBody> body, const std::vector<LinkVisual>& visuals) {
  btMultiBody* mb = body.get();
  std::vector<std::unique_ptr<btMultiBodyLinkCollider>> colliders;
  std::vector<std::unique_ptr<CollisionGeometry>> shapes;
  std::vector<int> collider_of(mb->getNumLinks() + 1, -1);  // by link + 1
  for (const LinkVisual& v : visuals) {
    if (v.object == nullptr || v.link < -1 || v.link >= mb->getNumLinks()) {
      throw std::invalid_argument("AddArticulation: a visual names no object or a link the body lacks");
    }
    if (collider_of[v.link + 1] >= 0) continue;
    auto shape = MakeCollisionShape(v.object->geometry, true);
    auto c = std::make_unique<btMultiBodyLinkCollider>(mb, v.link);
    c->setCollisionShape(shape->shape.get());
    if (v.link < 0) {
      mb->setBaseCollider(c.get());
    } else {
      mb->getLink(v.link).m_collider = c.get();
    }
    collider_of[v.link + 1] = static_cast<int>(colliders.size());
    colliders.push_back(std::move(c));
    shapes.push_back(std::move(shape));
  }
  btAlignedObjectArray<btQuaternion> scratch_q;
  btAlignedObjectArray<btVector3> scratch_m;
  mb->forwardKinematics(scratch_q, scratch_m);
  mb->updateCollisionObjectWorldTransforms(scratch_q, scratch_m);
  std::vector<btMultiBodyLinkCollider*> raw;
  for (auto& c : colliders) raw.push_back(c.get());
  world->AddMultiBody(std::move(body), std::move(colliders), std::move(shapes), /*collision=*/false);
  for (const LinkVisual& v : visuals) {
    Visual visual;
    visual.name = v.object->name;
    visual.shape = v.object->geometry;
    visual.rgba = Eigen::Vector4f(static_cast<float>(v.object->rgba[0]), static_cast<float>(v.object->rgba[1]),
                                  static_cast<float>(v.object->rgba[2]), static_cast<float>(v.object->rgba[3]));
    visual.texture = v.object->texture;
    visual.multibody = mb;
    visual.link = v.link;
    visual.X_BV = ToBullet(v.X_LV);
    const int id = world->AddVisual(visual);
    btMultiBodyLinkCollider* c = raw[collider_of[v.link + 1]];
    if (c->getUserIndex2() < 0) c->setUserIndex2(id);  // the collider carries its first visual's id
  }
  return mb;
}

btVector3 ObjectInertia(const ObjectConfig& object) {
  auto shape = MakeCollisionShape(object.geometry, true);
  btVector3 inertia(0, 0, 0);
  shape->shape->calculateLocalInertia(object.mass_kg, inertia);
  return inertia;
}

void ApplyJointEffort(btMultiBody* body, int link, double effort, double damping) {
  body->addJointTorque(link, effort - damping * body->getJointVel(link));
}

}  // namespace difftop
