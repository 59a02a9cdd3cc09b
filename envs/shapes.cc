#include "envs/shapes.h"

#include <BulletCollision/CollisionShapes/btShapeHull.h>

#include "core/paths.h"
#include "envs/render/mesh.h"

namespace difftop {
namespace {

btVector3 ToBt(const std::array<double, 3>& v) { return btVector3(v[0], v[1], v[2]); }

std::unique_ptr<btCollisionShape> MakePrimitive(const std::string& shape, const std::array<double, 3>& size_m,
                                                double radius_m, double height_m) {
  if (shape == "box") return std::make_unique<btBoxShape>(0.5 * ToBt(size_m));
  if (shape == "sphere") return std::make_unique<btSphereShape>(radius_m);
  if (shape == "cylinder") return std::make_unique<btCylinderShapeZ>(btVector3(radius_m, radius_m, 0.5 * height_m));
  if (shape == "capsule") return std::make_unique<btCapsuleShapeZ>(radius_m, height_m);
  return nullptr;
}

btVector3 PrimitiveHalfExtents(const std::string& shape, const std::array<double, 3>& size_m, double radius_m,
                               double height_m) {
  if (shape == "box") return 0.5 * ToBt(size_m);
  if (shape == "sphere") return btVector3(radius_m, radius_m, radius_m);
  if (shape == "cylinder") return btVector3(radius_m, radius_m, 0.5 * height_m);
  if (shape == "capsule") return btVector3(radius_m, radius_m, 0.5 * height_m + radius_m);
  return btVector3(0, 0, 0);
}

}  // namespace

btQuaternion QuaternionFromRpy(const std::array<double, 3>& rpy) {
  btQuaternion q;
  q.setEulerZYX(rpy[2], rpy[1], rpy[0]);  // R = Rz(yaw) Ry(pitch) Rx(roll)
  return q;
}

std::unique_ptr<CollisionGeometry> MakeCollisionShape(const ShapeConfig& config, bool dynamic) {
  auto geometry = std::make_unique<CollisionGeometry>();
  if (auto primitive = MakePrimitive(config.shape, config.size_m, config.radius_m, config.height_m)) {
    geometry->shape = std::move(primitive);
  } else if (config.shape == "compound") {
    auto compound = std::make_unique<btCompoundShape>(/*enableDynamicAabbTree=*/false);
    for (const ShapePart& part : config.parts) {
      auto child = MakePrimitive(part.shape, part.size_m, part.radius_m, part.height_m);
      compound->addChildShape(btTransform(QuaternionFromRpy(part.rpy_rad), ToBt(part.position_m)), child.get());
      geometry->children.push_back(std::move(child));
    }
    geometry->shape = std::move(compound);
  } else if (config.shape == "mesh") {
    const std::string path = ResolveAsset(config.mesh, config.source_dir);
    const TriangleMesh mesh = LoadMesh(path, config.mesh_scale);
    if (dynamic) {
      auto hull = std::make_unique<btConvexHullShape>();
      for (const Eigen::Vector3f& p : mesh.positions) hull->addPoint(btVector3(p.x(), p.y(), p.z()), false);
      hull->recalcLocalAabb();
      hull->optimizeConvexHull();
      geometry->shape = std::move(hull);
    } else {
      geometry->triangles = std::make_unique<btTriangleMesh>();
      for (std::size_t i = 0; i + 2 < mesh.indices.size(); i += 3) {
        const Eigen::Vector3f& a = mesh.positions[mesh.indices[i]];
        const Eigen::Vector3f& b = mesh.positions[mesh.indices[i + 1]];
        const Eigen::Vector3f& c = mesh.positions[mesh.indices[i + 2]];
        geometry->triangles->addTriangle(btVector3(a.x(), a.y(), a.z()), btVector3(b.x(), b.y(), b.z()),
                                         btVector3(c.x(), c.y(), c.z()));
      }
      geometry->shape = std::make_unique<btBvhTriangleMeshShape>(geometry->triangles.get(), true);
    }
  } else {
    throw ConfigError(config.where, "unknown shape '" + config.shape + "'");
  }
  geometry->shape->setMargin(dynamic && config.shape == "mesh" ? 0.001 : geometry->shape->getMargin());
  return geometry;
}

btVector3 ShapeHalfExtents(const ShapeConfig& config) {
  if (config.shape == "compound") {
    btVector3 lo(1e9, 1e9, 1e9), hi(-1e9, -1e9, -1e9);
    for (const ShapePart& part : config.parts) {
      const btVector3 h = PrimitiveHalfExtents(part.shape, part.size_m, part.radius_m, part.height_m);
      const btMatrix3x3 R(QuaternionFromRpy(part.rpy_rad));
      btVector3 extent(0, 0, 0);
      for (int i = 0; i < 3; ++i) extent[i] = R[i].absolute().dot(h);
      lo.setMin(ToBt(part.position_m) - extent);
      hi.setMax(ToBt(part.position_m) + extent);
    }
    return (hi - lo) * 0.5;  // half size of the bounding box (not necessarily centred)
  }
  return PrimitiveHalfExtents(config.shape, config.size_m, config.radius_m, config.height_m);
}

}  // namespace difftop
