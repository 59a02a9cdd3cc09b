#pragma once
/// Geometry of scene objects, as written in task YAML, and its Bullet collision shape.
///
///   - name: cube
///     shape: box            # box | sphere | cylinder | capsule | mesh | compound
///     size_m: [0.04, 0.04, 0.04]   # box: full extents along x, y, z
///
/// Conventions (they match Bullet's): a box is centred at its frame origin; cylinders and capsules have
/// their axis along z and are centred (height_m is the full length of the cylindrical part; a capsule
/// adds a half sphere at each end); meshes are in their file's own frame, scaled by mesh_scale; a
/// compound is a set of primitive parts, each at its own pose in the object frame.

#include <btBulletCollisionCommon.h>

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "core/limits.h"
#include "core/yaml_io.h"

namespace difftop {

/// A primitive part of a compound shape.
struct ShapePart {
  std::string shape = "box";  // box | sphere | cylinder | capsule
  std::array<double, 3> size_m = {0.04, 0.04, 0.04};
  double radius_m = 0.02;
  double height_m = 0.04;
  std::array<double, 3> position_m = {0.0, 0.0, 0.0};  // part origin in the object frame
  std::array<double, 3> rpy_rad = {0.0, 0.0, 0.0};     // part orientation (roll, pitch, yaw; extrinsic xyz)
  template <class A>
  void Serialize(A* a) {
    a->Visit("shape", &shape, Constraint::OneOf({"box", "sphere", "cylinder", "capsule"}));
    a->Visit("size_m", &size_m, Constraint::Range(limits::kMinLength, limits::kMaxLength));
    a->Visit("radius_m", &radius_m, Constraint::Range(limits::kMinLength, limits::kMaxLength));
    a->Visit("height_m", &height_m, Constraint::Range(limits::kMinLength, limits::kMaxLength));
    a->Visit("position_m", &position_m, Constraint::Range(-limits::kMaxPosition, limits::kMaxPosition));
    a->Visit("rpy_rad", &rpy_rad, Constraint::Range(-limits::kMaxAngle, limits::kMaxAngle));
  }
};

/// The geometry of one object. Its keys are written inline in the object's YAML map.
struct ShapeConfig {
  std::string shape = "box";  // box | sphere | cylinder | capsule | mesh | compound
  std::array<double, 3> size_m = {0.04, 0.04, 0.04};  // box: full extents
  double radius_m = 0.02;                             // sphere, cylinder, capsule
  double height_m = 0.04;                             // cylinder, capsule: length along z
  std::string mesh;                                   // mesh: OBJ/STL path, relative to assets/
  double mesh_scale = 1.0;                            // mesh: uniform scale of the file's units to metres
  std::vector<ShapePart> parts;                       // compound
  std::string source_dir;  // directory of the YAML that named the mesh (not serialized)
  SourceLocation where;    // where the object was written (for errors found after loading)

  template <class A>
  void Serialize(A* a) {
    a->Location(&where);
    a->Visit("shape", &shape, Constraint::OneOf({"box", "sphere", "cylinder", "capsule", "mesh", "compound"}));
    a->Visit("size_m", &size_m, Constraint::Range(limits::kMinLength, limits::kMaxLength));
    a->Visit("radius_m", &radius_m, Constraint::Range(limits::kMinLength, limits::kMaxLength));
    a->Visit("height_m", &height_m, Constraint::Range(limits::kMinLength, limits::kMaxLength));
    a->Visit("mesh", &mesh);
    a->Visit("mesh_scale", &mesh_scale, Constraint::Range(1e-06, 1000.0));
    a->Visit("parts", &parts);
    a->Require(shape != "mesh" || !mesh.empty(), "shape 'mesh' needs a 'mesh' file (relative to assets/)");
    a->Require(shape != "compound" || !parts.empty(), "shape 'compound' needs a non-empty 'parts' list");
  }
};

/// A Bullet collision shape with everything it points to (compound children, triangle data).
struct CollisionGeometry {
  std::unique_ptr<btCollisionShape> shape;
  std::vector<std::unique_ptr<btCollisionShape>> children;
  std::unique_ptr<btTriangleMesh> triangles;
};

/// Builds the Bullet collision shape. `dynamic` objects with a mesh get the convex hull of its vertices
/// (Bullet has no robust concave dynamic shapes); static meshes keep their exact triangles. Throws
/// DataError for a missing or unreadable mesh file, naming the file and where it looked.
std::unique_ptr<CollisionGeometry> MakeCollisionShape(const ShapeConfig& config, bool dynamic);

/// Axis-aligned half extents of the shape in its own frame (for placement and sanity checks).
btVector3 ShapeHalfExtents(const ShapeConfig& config);

/// Roll-pitch-yaw (extrinsic x, then y, then z) to a rotation.
btQuaternion QuaternionFromRpy(const std::array<double, 3>& rpy);

}  // namespace difftop
