#pragma once
/// Triangle meshes for the renderer: primitive builders that match Bullet's shapes, and assimp loading.
///
/// Every mesh is in its object's own frame O, in metres. The builders follow Bullet's conventions exactly,
/// so a body's collision shape and its rendered mesh share frame and size:
///
///   btBoxShape(btVector3(a, b, c))            <->  MakeBox({a, b, c})
///   btSphereShape(r)                          <->  MakeSphere(r)
///   btCylinderShapeZ(btVector3(r, r, h))      <->  MakeCylinderZ(r, h)
///   btCapsuleShapeZ(r, 2 * h)                 <->  MakeCapsuleZ(r, h)
///   btCompoundShape of boxes                  <->  MergeMeshes({TransformMesh(MakeBox(...), X_OB), ...})
///
/// Bullet's dimensions include the collision margin (btBoxShape and btCylinderShape shrink their inner
/// shape by the margin), so the outer size is the one given to the constructor; the margin only rounds
/// the edges by its radius (0.04 m by default: set a small margin where edges matter).
///
/// Curved surfaces are tessellated with their vertices on the true surface, so the mesh lies inside it.
/// The largest distance between the mesh and the true surface (the tessellation error) is stated at
/// each builder.
///
/// Example:
///   TriangleMesh t = LoadMesh(ResolveAsset("meshes/t_block.obj"));
///   TriangleMesh can = MakeCylinderZ(0.03, 0.05);   // 0.06 m wide, 0.10 m tall
///
/// Thread-safety: all functions are reentrant.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

namespace difftop {

/// An indexed triangle mesh in its object's frame, metres.
struct TriangleMesh {
  std::vector<Eigen::Vector3f> positions;
  /// One unit normal per position (flat faces have their own vertices with the face normal).
  std::vector<Eigen::Vector3f> normals;
  /// Texture coordinates, one per position, or empty. OBJ convention: (0, 0) is the bottom-left corner of
  /// the image, v points up.
  std::vector<Eigen::Vector2f> uvs;
  /// Three indices per triangle, counter-clockwise seen from outside (the side the normals point to).
  std::vector<uint32_t> indices;

  int num_vertices() const { return static_cast<int>(positions.size()); }
  int num_triangles() const { return static_cast<int>(indices.size() / 3); }
  /// True if the mesh is well formed (sizes agree, indices in range, a multiple of 3 indices, finite
  /// positions); else false with what is wrong in *error.
  bool IsValid(std::string* error) const;
};

/// A box centred at the origin with the given half extents along x, y, z (btBoxShape). 24 vertices (4 per
/// face, flat normals), 12 triangles, UVs spanning [0, 1]^2 on every face. Exact.
TriangleMesh MakeBox(const Eigen::Vector3d& half_extents);

/// A sphere centred at the origin (btSphereShape): `rings` bands of latitude from +z to -z, `segments`
/// meridians; smooth normals. Tessellation error <= r * (1 - cos(pi / segments) * cos(pi / (2 * rings)))
/// (0.0096 r with the defaults: 0.19 mm for r = 0.02 m). Requires rings >= 2, segments >= 3.
TriangleMesh MakeSphere(double radius, int rings = 16, int segments = 32);

/// A cylinder about z (btCylinderShapeZ with half extents (radius, radius, half_height)): z in
/// [-half_height, half_height], a `segments`-sided side with smooth normals and two flat caps.
/// Tessellation error <= r * (1 - cos(pi / segments)) (r = 0.03 m, 48 segments: 64 um); the cross-section
/// is the regular polygon inscribed in the circle, area (segments / 2) r^2 sin(2 pi / segments).
/// Requires segments >= 3.
TriangleMesh MakeCylinderZ(double radius, double half_height, int segments = 48);

/// A capsule about z (btCapsuleShapeZ(radius, 2 * half_height)): a cylinder of half length `half_height`
/// and two hemispherical caps, so z spans [-half_height - radius, half_height + radius]; smooth normals.
/// `cap_rings` latitude bands per hemisphere. Tessellation error
/// <= r * (1 - cos(pi / segments) * cos(pi / (4 * cap_rings))) on the caps (0.0096 r with the defaults),
/// r * (1 - cos(pi / segments)) on the cylinder. Requires segments >= 3, cap_rings >= 1.
TriangleMesh MakeCapsuleZ(double radius, double half_height, int segments = 32, int cap_rings = 8);

/// Loads a mesh file with assimp (OBJ, STL, PLY, glTF, ... everything assimp reads): all meshes of the
/// file, node transforms applied, polygons triangulated, smooth normals generated where the file has none,
/// flat face normals (from the winding) for parts whose file normals are zero, UVs kept if every part has
/// them (else `uvs` is empty), points and lines dropped, positions multiplied by `scale` (> 0). `path` is
/// used as is (resolve asset references with ResolveAsset first).
/// Throws DataError "<path>: ..." with assimp's message if the file is missing or unreadable, or if it
/// holds no triangles.
TriangleMesh LoadMesh(const std::string& path, double scale = 1.0);

/// The mesh expressed in frame A, given the pose X_AB of its frame B in A.
TriangleMesh TransformMesh(const TriangleMesh& mesh_B, const Eigen::Isometry3d& X_AB);

/// All meshes in one (same frame). UVs are kept only if every part has them.
TriangleMesh MergeMeshes(const std::vector<TriangleMesh>& meshes);

/// The enclosed volume, m^3 (divergence theorem; positive for a closed mesh wound counter-clockwise seen
/// from outside). Meaningful only for closed meshes.
double SignedVolume(const TriangleMesh& mesh);

}  // namespace difftop
