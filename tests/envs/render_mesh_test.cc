#include <btBulletCollisionCommon.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "core/errors.h"
#include "core/paths.h"
#include "envs/render/mesh.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;

/// Every triangle is counter-clockwise seen from the side its vertex normals point to, and the normals
/// are unit length.
void ExpectOutwardWinding(const TriangleMesh& mesh) {
  std::string error;
  ASSERT_TRUE(mesh.IsValid(&error)) << error;
  for (const Eigen::Vector3f& n : mesh.normals) ASSERT_NEAR(n.norm(), 1.0f, 1e-5f);
  for (int t = 0; t < mesh.num_triangles(); ++t) {
    const uint32_t a = mesh.indices[3 * t], b = mesh.indices[3 * t + 1], c = mesh.indices[3 * t + 2];
    const Eigen::Vector3f face =
        (mesh.positions[b] - mesh.positions[a]).cross(mesh.positions[c] - mesh.positions[a]);
    ASSERT_GT(face.norm(), 0.0f) << "degenerate triangle " << t;
    ASSERT_GT(face.dot(mesh.normals[a] + mesh.normals[b] + mesh.normals[c]), 0.0f) << "triangle " << t;
  }
}

/// Largest and smallest value of f over points sampled on every triangle (vertices, edge midpoints,
/// centroid and a grid of barycentric points).
template <class F>
std::pair<double, double> RangeOverSurface(const TriangleMesh& mesh, F f) {
  double lo = INFINITY, hi = -INFINITY;
  constexpr int kSteps = 8;
  for (int t = 0; t < mesh.num_triangles(); ++t) {
    const Eigen::Vector3d a = mesh.positions[mesh.indices[3 * t]].cast<double>();
    const Eigen::Vector3d b = mesh.positions[mesh.indices[3 * t + 1]].cast<double>();
    const Eigen::Vector3d c = mesh.positions[mesh.indices[3 * t + 2]].cast<double>();
    for (int i = 0; i <= kSteps; ++i) {
      for (int j = 0; i + j <= kSteps; ++j) {
        const double u = static_cast<double>(i) / kSteps, v = static_cast<double>(j) / kSteps;
        const double value = f(a + u * (b - a) + v * (c - a));
        lo = std::min(lo, value);
        hi = std::max(hi, value);
      }
    }
  }
  return {lo, hi};
}

TEST(RenderMesh, BoxIsExactWithFlatNormals) {
  const TriangleMesh box = MakeBox({0.1, 0.2, 0.3});
  ExpectOutwardWinding(box);
  EXPECT_EQ(box.num_vertices(), 24);
  EXPECT_EQ(box.num_triangles(), 12);
  EXPECT_EQ(box.uvs.size(), 24u);
  EXPECT_NEAR(SignedVolume(box), 0.2 * 0.4 * 0.6, 1e-8);  // float positions
  for (int i = 0; i < box.num_vertices(); ++i) {
    EXPECT_NEAR(std::abs(box.positions[i].x()), 0.1f, 1e-7f);
    EXPECT_NEAR(std::abs(box.positions[i].y()), 0.2f, 1e-7f);
    EXPECT_NEAR(std::abs(box.positions[i].z()), 0.3f, 1e-7f);
    // Flat: the normal is the axis of the face the vertex lies on.
    const Eigen::Vector3f& n = box.normals[i];
    int axis = 0;
    n.cwiseAbs().maxCoeff(&axis);
    EXPECT_EQ(std::abs(n[axis]), 1.0f);
    EXPECT_EQ(n.cwiseAbs().sum(), 1.0f);
    EXPECT_GT(n[axis] * box.positions[i][axis], 0.0f);
  }
}

TEST(RenderMesh, SphereTessellationErrorIsWithinTheDocumentedBound) {
  const double r = 0.02;
  const int rings = 16, segments = 32;
  const TriangleMesh sphere = MakeSphere(r, rings, segments);
  ExpectOutwardWinding(sphere);
  const double bound = r * (1.0 - std::cos(M_PI / segments) * std::cos(M_PI / (2 * rings)));
  const auto [lo, hi] = RangeOverSurface(sphere, [](const Eigen::Vector3d& p) { return p.norm(); });
  EXPECT_LE(hi, r + 1e-7);
  EXPECT_GE(lo, r - bound - 1e-7);
  EXPECT_LE(lo, r - 0.5 * bound) << "the bound should be nearly attained (it is tight at the equator)";
  EXPECT_GT(SignedVolume(sphere), 0.0);
}

TEST(RenderMesh, CylinderMatchesBulletCylinderZ) {
  const double r = 0.03, h = 0.05;
  const int segments = 48;
  const TriangleMesh cylinder = MakeCylinderZ(r, h, segments);
  ExpectOutwardWinding(cylinder);
  // Inscribed polygon prism: exact volume.
  EXPECT_NEAR(SignedVolume(cylinder), 0.5 * segments * r * r * std::sin(2 * M_PI / segments) * 2 * h, 1e-10);
  const double bound = r * (1.0 - std::cos(M_PI / segments));
  const auto [lo_r, hi_r] = RangeOverSurface(cylinder, [h](const Eigen::Vector3d& p) {
    // Radius of side points only (caps are inside the circle anyway).
    return std::abs(std::abs(p.z()) - h) < 1e-7 ? NAN : std::hypot(p.x(), p.y());
  });
  EXPECT_LE(hi_r, r + 1e-7);
  EXPECT_GE(lo_r, r - bound - 1e-7);
  const auto [lo_z, hi_z] = RangeOverSurface(cylinder, [](const Eigen::Vector3d& p) { return p.z(); });
  EXPECT_NEAR(lo_z, -h, 1e-7);
  EXPECT_NEAR(hi_z, h, 1e-7);
  // The caps are flat: every vertex at z = +-h that belongs to a cap has normal +-z.
  int cap_vertices = 0;
  for (int i = 0; i < cylinder.num_vertices(); ++i) {
    if (std::abs(cylinder.normals[i].z()) > 0.5f) {
      EXPECT_EQ(cylinder.normals[i].cwiseAbs(), Eigen::Vector3f::UnitZ());
      EXPECT_NEAR(std::abs(cylinder.positions[i].z()), h, 1e-7);
      ++cap_vertices;
    }
  }
  EXPECT_GT(cap_vertices, 2 * segments);
}

TEST(RenderMesh, CapsuleMatchesBulletCapsuleZ) {
  const double r = 0.02, h = 0.04;
  const int segments = 32, cap_rings = 8;
  const TriangleMesh capsule = MakeCapsuleZ(r, h, segments, cap_rings);
  ExpectOutwardWinding(capsule);
  // Distance to the capsule's axis segment [-h, h] on z is the radius (minus tessellation error).
  const double bound = r * (1.0 - std::cos(M_PI / segments) * std::cos(M_PI / (4 * cap_rings)));
  const auto [lo, hi] = RangeOverSurface(capsule, [h](const Eigen::Vector3d& p) {
    return (p - Eigen::Vector3d(0, 0, std::clamp(p.z(), -h, h))).norm();
  });
  EXPECT_LE(hi, r + 1e-7);
  EXPECT_GE(lo, r - bound - 1e-7);
  const auto [lo_z, hi_z] = RangeOverSurface(capsule, [](const Eigen::Vector3d& p) { return p.z(); });
  EXPECT_NEAR(lo_z, -h - r, 1e-7);
  EXPECT_NEAR(hi_z, h + r, 1e-7);
}

/// Checks that the mesh and the Bullet shape have the same support function h(d) = max_{p in shape} d.p in
/// many directions: h_bullet(d) - tessellation_error <= h_mesh(d) <= h_bullet(d) + rounding_m (+ 1e-6 for
/// float rounding). `rounding_m`: btCylinderShape's support is its inner shape grown by a sphere of radius
/// margin, i.e. the sharp cylinder with edges rounded, inside it by less than the margin (btBoxShape's
/// support adds the margin per axis and stays sharp).
void ExpectSameSupport(const TriangleMesh& mesh, const btConvexShape& shape, double tessellation_error,
                       double rounding_m = 0.0) {
  constexpr int kDirections = 400;
  for (int i = 0; i < kDirections; ++i) {
    // Fibonacci sphere: evenly spread unit directions.
    const double z = 1.0 - 2.0 * (i + 0.5) / kDirections;
    const double phi = i * M_PI * (3.0 - std::sqrt(5.0));
    const Eigen::Vector3d d(std::sqrt(1.0 - z * z) * std::cos(phi), std::sqrt(1.0 - z * z) * std::sin(phi),
                            z);
    double h_mesh = -INFINITY;
    for (const Eigen::Vector3f& p : mesh.positions) h_mesh = std::max(h_mesh, d.dot(p.cast<double>()));
    const btVector3 s = shape.localGetSupportingVertex(btVector3(d.x(), d.y(), d.z()));
    const double h_bullet = d.x() * s.x() + d.y() * s.y() + d.z() * s.z();
    EXPECT_LE(h_mesh, h_bullet + rounding_m + 1e-6) << "direction " << d.transpose();
    EXPECT_GE(h_mesh, h_bullet - tessellation_error - 1e-6) << "direction " << d.transpose();
  }
}

TEST(RenderMesh, PrimitivesMatchBulletShapes) {
  constexpr double kMargin = 1e-4;
  btBoxShape box(btVector3(0.05, 0.02, 0.03));
  box.setMargin(kMargin);
  ExpectSameSupport(MakeBox({0.05, 0.02, 0.03}), box, 0.0);
  btSphereShape sphere(0.04);
  ExpectSameSupport(MakeSphere(0.04, 16, 32), sphere, 0.04 * (1 - std::cos(M_PI / 32) * std::cos(M_PI / 32)));
  btCylinderShapeZ cylinder(btVector3(0.03, 0.03, 0.07));
  cylinder.setMargin(kMargin);
  ExpectSameSupport(MakeCylinderZ(0.03, 0.07, 48), cylinder, 0.03 * (1 - std::cos(M_PI / 48)), kMargin);
  btCapsuleShapeZ capsule(0.02, 2 * 0.05);
  ExpectSameSupport(MakeCapsuleZ(0.02, 0.05, 32, 8), capsule,
                    0.02 * (1 - std::cos(M_PI / 32) * std::cos(M_PI / 32)));
}

TEST(RenderMesh, BuildersRejectBadSizes) {
  EXPECT_THROW(MakeBox({0.1, 0.0, 0.1}), std::invalid_argument);
  EXPECT_THROW(MakeSphere(-1.0), std::invalid_argument);
  EXPECT_THROW(MakeSphere(1.0, 1, 8), std::invalid_argument);
  EXPECT_THROW(MakeCylinderZ(0.1, 0.1, 2), std::invalid_argument);
  EXPECT_THROW(MakeCapsuleZ(0.1, NAN), std::invalid_argument);
}

TEST(RenderMesh, TBlockAssetHasTheDocumentedShape) {
  const TriangleMesh t = LoadMesh(ResolveAsset("meshes/t_block.obj"));
  ExpectOutwardWinding(t);
  EXPECT_EQ(t.num_triangles(), 24);
  EXPECT_EQ(t.uvs.size(), t.positions.size());
  // Two boxes: 0.1 x 0.025 x 0.03 and 0.025 x 0.075 x 0.03.
  EXPECT_NEAR(SignedVolume(t), 1.3125e-4, 1e-10);
  Eigen::Vector3f lo = t.positions[0], hi = t.positions[0];
  for (const Eigen::Vector3f& p : t.positions) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  EXPECT_NEAR(lo.x(), -0.05, 1e-7);
  EXPECT_NEAR(hi.x(), 0.05, 1e-7);
  EXPECT_NEAR(lo.y(), -0.075 + 1.0 / 112, 1e-7);
  EXPECT_NEAR(hi.y(), 0.025 + 1.0 / 112, 1e-7);
  EXPECT_NEAR(lo.z(), -0.015, 1e-7);
  EXPECT_NEAR(hi.z(), 0.015, 1e-7);
  // The origin is the centroid: the first moment of the solid vanishes (sum over tetrahedra).
  Eigen::Vector3d moment = Eigen::Vector3d::Zero();
  for (int k = 0; k < t.num_triangles(); ++k) {
    const Eigen::Vector3d a = t.positions[t.indices[3 * k]].cast<double>();
    const Eigen::Vector3d b = t.positions[t.indices[3 * k + 1]].cast<double>();
    const Eigen::Vector3d c = t.positions[t.indices[3 * k + 2]].cast<double>();
    moment += a.dot(b.cross(c)) / 6.0 * (a + b + c) / 4.0;
  }
  EXPECT_LT(moment.norm(), 1e-11);
}

TEST(RenderMesh, MugAndDrawerHandleAssetsLoad) {
  const TriangleMesh mug = LoadMesh(ResolveAsset("meshes/mug.obj"));
  ExpectOutwardWinding(mug);
  EXPECT_GT(mug.num_triangles(), 500);
  // Mug body volume (outer prism minus cavity, 48-gons) plus a positive handle volume.
  const double k = 0.5 * 48 * std::sin(2 * M_PI / 48);
  const double body = k * (0.04 * 0.04 * 0.09 - 0.036 * 0.036 * (0.09 - 0.008));
  EXPECT_GT(SignedVolume(mug), body);
  EXPECT_LT(SignedVolume(mug), body + M_PI * 0.006 * 0.006 * M_PI * 0.025);
  const TriangleMesh handle = LoadMesh(ResolveAsset("meshes/drawer_handle.obj"));
  ExpectOutwardWinding(handle);
  EXPECT_NEAR(SignedVolume(handle), 2 * 0.03 * 0.012 * 0.012 + 0.012 * 0.114 * 0.012, 1e-10);
}

TEST(RenderMesh, LoadMeshScalesAndReadsStlWithoutUvs) {
  const std::string path = (std::filesystem::temp_directory_path() / "difftop_render_mesh_test.stl").string();
  {
    // A tetrahedron with its right angle at the origin, legs 1 (in file units), faces wound outwards.
    std::ofstream out(path);
    const char* facets[4][3] = {{"0 0 0", "0 1 0", "1 0 0"},
                                {"0 0 0", "1 0 0", "0 0 1"},
                                {"0 0 0", "0 0 1", "0 1 0"},
                                {"1 0 0", "0 1 0", "0 0 1"}};
    out << "solid tet\n";
    for (const auto& f : facets) {
      out << " facet normal 0 0 0\n  outer loop\n";
      for (const char* v : f) out << "   vertex " << v << "\n";
      out << "  endloop\n endfacet\n";
    }
    out << "endsolid tet\n";
  }
  const TriangleMesh tet = LoadMesh(path, 0.5);
  std::filesystem::remove(path);
  ExpectOutwardWinding(tet);
  EXPECT_EQ(tet.num_triangles(), 4);
  EXPECT_TRUE(tet.uvs.empty());
  EXPECT_NEAR(SignedVolume(tet), 0.125 / 6.0, 1e-9);
}

TEST(RenderMesh, LoadMeshMissingOrUnreadableFileNamesThePath) {
  try {
    LoadMesh("/nonexistent/difftop/no_such_mesh.obj");
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_THAT(e.what(), HasSubstr("/nonexistent/difftop/no_such_mesh.obj: cannot load mesh"));
    EXPECT_THAT(e.what(), HasSubstr("assimp"));
  }
  const std::string path = (std::filesystem::temp_directory_path() / "difftop_render_garbage.obj").string();
  {
    std::ofstream out(path);
    out << "this is not a mesh\n";
  }
  try {
    LoadMesh(path);
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_THAT(e.what(), HasSubstr(path + ": "));
  }
  std::filesystem::remove(path);
}

TEST(RenderMesh, TransformAndMergeKeepGeometry) {
  Eigen::Isometry3d X_AB = Eigen::Isometry3d::Identity();
  X_AB.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  X_AB.translation() = Eigen::Vector3d(0.3, -0.2, 0.1);
  const TriangleMesh box_B = MakeBox({0.05, 0.02, 0.03});
  const TriangleMesh box_A = TransformMesh(box_B, X_AB);
  ExpectOutwardWinding(box_A);
  EXPECT_NEAR(SignedVolume(box_A), SignedVolume(box_B), 1e-9);
  EXPECT_TRUE(box_A.positions[5].cast<double>().isApprox(X_AB * box_B.positions[5].cast<double>(), 1e-6));
  const TriangleMesh merged = MergeMeshes({box_B, box_A, MakeCylinderZ(0.01, 0.01, 8)});
  ExpectOutwardWinding(merged);
  EXPECT_EQ(merged.num_triangles(), 12 + 12 + MakeCylinderZ(0.01, 0.01, 8).num_triangles());
  EXPECT_EQ(merged.uvs.size(), merged.positions.size());
  TriangleMesh no_uvs = MakeBox({0.1, 0.1, 0.1});
  no_uvs.uvs.clear();
  EXPECT_TRUE(MergeMeshes({box_B, no_uvs}).uvs.empty());
}

TEST(RenderMesh, IsValidFindsBrokenMeshes) {
  TriangleMesh m = MakeBox({0.1, 0.1, 0.1});
  std::string error = "unchanged";
  EXPECT_TRUE(m.IsValid(&error));
  EXPECT_EQ(error, "");
  m.indices.push_back(99);
  EXPECT_FALSE(m.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("not a multiple of 3"));
  m.indices.push_back(0);
  m.indices.push_back(1);
  EXPECT_FALSE(m.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("index 99 out of range"));
  m = MakeBox({0.1, 0.1, 0.1});
  m.normals.pop_back();
  EXPECT_FALSE(m.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("normals.size() = 23"));
  m = MakeBox({0.1, 0.1, 0.1});
  m.positions[3].x() = NAN;
  EXPECT_FALSE(m.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("position 3 is not finite"));
}

}  // namespace
}  // namespace difftop
