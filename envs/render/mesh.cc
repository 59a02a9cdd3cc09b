#include "envs/render/mesh.h"

#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <assimp/Importer.hpp>
#include <cmath>
#include <stdexcept>

#include "core/errors.h"

namespace difftop {
namespace {

/// One row of a surface-of-revolution profile: radius and height of the row, and the normal's radial and
/// axial components there.
struct ProfileRow {
  double r, z, n_r, n_z;
};

/// Appends triangle (a, b, c), ordered so that it is counter-clockwise seen from the side its vertex
/// normals point to.
void AddTriangleFacingNormals(uint32_t a, uint32_t b, uint32_t c, TriangleMesh* mesh) {
  const auto& p = mesh->positions;
  const auto& n = mesh->normals;
  const Eigen::Vector3f face = (p[b] - p[a]).cross(p[c] - p[a]);
  const bool ccw = face.dot(n[a] + n[b] + n[c]) > 0.0f;
  mesh->indices.insert(mesh->indices.end(), {a, ccw ? b : c, ccw ? c : b});
}

/// A surface of revolution about z. Consecutive rows of a strip are joined by a band of `segments` quads
/// (two triangles, one where a row sits on the axis). Each row has segments + 1 vertices (the seam is
/// duplicated for the UVs: u = angle / 2 pi, v = 1 - arc length / total arc length over all strips).
TriangleMesh MakeLathe(const std::vector<std::vector<ProfileRow>>& strips, int segments) {
  double total_length = 0.0;
  for (const auto& strip : strips) {
    for (size_t i = 1; i < strip.size(); ++i) {
      total_length += std::hypot(strip[i].r - strip[i - 1].r, strip[i].z - strip[i - 1].z);
    }
  }
  TriangleMesh mesh;
  double length = 0.0;
  for (const auto& strip : strips) {
    const uint32_t first = static_cast<uint32_t>(mesh.positions.size());
    for (size_t i = 0; i < strip.size(); ++i) {
      if (i > 0) length += std::hypot(strip[i].r - strip[i - 1].r, strip[i].z - strip[i - 1].z);
      const ProfileRow& row = strip[i];
      for (int j = 0; j <= segments; ++j) {
        const double phi = 2.0 * M_PI * (j % segments) / segments;
        const double c = std::cos(phi), s = std::sin(phi);
        mesh.positions.emplace_back(row.r * c, row.r * s, row.z);
        mesh.normals.push_back(Eigen::Vector3d(row.n_r * c, row.n_r * s, row.n_z).normalized().cast<float>());
        mesh.uvs.emplace_back(static_cast<float>(j) / segments, 1.0 - length / total_length);
      }
    }
    const uint32_t stride = segments + 1;
    for (size_t i = 0; i + 1 < strip.size(); ++i) {
      for (int j = 0; j < segments; ++j) {
        const uint32_t a = first + i * stride + j, b = a + stride, c = b + 1, d = a + 1;
        if (strip[i + 1].r > 0.0) AddTriangleFacingNormals(a, b, c, &mesh);
        if (strip[i].r > 0.0) AddTriangleFacingNormals(a, c, d, &mesh);
      }
    }
  }
  return mesh;
}

/// The mesh with three vertices of its own per triangle, each with the triangle's face normal (from
/// its counter-clockwise winding).
TriangleMesh FlatShaded(const TriangleMesh& mesh) {
  TriangleMesh flat;
  for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
    const Eigen::Vector3f& a = mesh.positions[mesh.indices[t]];
    const Eigen::Vector3f& b = mesh.positions[mesh.indices[t + 1]];
    const Eigen::Vector3f& c = mesh.positions[mesh.indices[t + 2]];
    const Eigen::Vector3f face = (b - a).cross(c - a);
    const Eigen::Vector3f n = face.norm() > 0.0f ? face.normalized() : Eigen::Vector3f::UnitZ();
    for (int k = 0; k < 3; ++k) {
      flat.indices.push_back(static_cast<uint32_t>(flat.positions.size()));
      flat.positions.push_back(mesh.positions[mesh.indices[t + k]]);
      flat.normals.push_back(n);
      if (!mesh.uvs.empty()) flat.uvs.push_back(mesh.uvs[mesh.indices[t + k]]);
    }
  }
  return flat;
}

void CheckPositive(double x, const char* name, const char* function) {
  if (!(x > 0.0) || !std::isfinite(x)) {
    throw std::invalid_argument(std::string(function) + ": " + name + " must be positive and finite, got " +
                                std::to_string(x));
  }
}

}  // namespace

bool TriangleMesh::IsValid(std::string* error) const {
  std::string problem;
  if (normals.size() != positions.size()) {
    problem = "normals.size() = " + std::to_string(normals.size()) +
              " but positions.size() = " + std::to_string(positions.size());
  } else if (!uvs.empty() && uvs.size() != positions.size()) {
    problem = "uvs.size() = " + std::to_string(uvs.size()) +
              " but positions.size() = " + std::to_string(positions.size()) +
              " (uvs must be empty or one per position)";
  } else if (indices.size() % 3 != 0) {
    problem = "indices.size() = " + std::to_string(indices.size()) + " is not a multiple of 3";
  }
  for (size_t k = 0; k < indices.size() && problem.empty(); ++k) {
    if (indices[k] >= positions.size()) {
      problem = "index " + std::to_string(indices[k]) + " out of range (" + std::to_string(positions.size()) +
                " positions)";
    }
  }
  for (size_t k = 0; k < positions.size() && problem.empty(); ++k) {
    if (!positions[k].allFinite()) problem = "position " + std::to_string(k) + " is not finite";
  }
  if (error != nullptr) *error = problem;
  return problem.empty();
}

TriangleMesh MakeBox(const Eigen::Vector3d& half_extents) {
  for (int k = 0; k < 3; ++k) CheckPositive(half_extents[k], "half_extents", "MakeBox");
  TriangleMesh mesh;
  const Eigen::Vector3f h = half_extents.cast<float>();
  for (int axis = 0; axis < 3; ++axis) {
    for (float sign : {1.0f, -1.0f}) {
      // Tangent axes with u x v = normal, so the corners below run counter-clockwise seen from outside.
      int u_axis = (axis + 1) % 3, v_axis = (axis + 2) % 3;
      if (sign < 0.0f) std::swap(u_axis, v_axis);
      Eigen::Vector3f n = Eigen::Vector3f::Zero();
      n[axis] = sign;
      const uint32_t first = static_cast<uint32_t>(mesh.positions.size());
      for (const auto& [su, sv] : {std::pair{-1.0f, -1.0f}, {1.0f, -1.0f}, {1.0f, 1.0f}, {-1.0f, 1.0f}}) {
        Eigen::Vector3f p = Eigen::Vector3f::Zero();
        p[axis] = sign * h[axis];
        p[u_axis] = su * h[u_axis];
        p[v_axis] = sv * h[v_axis];
        mesh.positions.push_back(p);
        mesh.normals.push_back(n);
        mesh.uvs.emplace_back(0.5f * (su + 1.0f), 0.5f * (sv + 1.0f));
      }
      mesh.indices.insert(mesh.indices.end(), {first, first + 1, first + 2, first, first + 2, first + 3});
    }
  }
  return mesh;
}

TriangleMesh MakeSphere(double radius, int rings, int segments) {
  CheckPositive(radius, "radius", "MakeSphere");
  if (rings < 2 || segments < 3) {
    throw std::invalid_argument("MakeSphere: need rings >= 2 and segments >= 3, got rings = " +
                                std::to_string(rings) + ", segments = " + std::to_string(segments));
  }
  std::vector<ProfileRow> strip;
  for (int i = 0; i <= rings; ++i) {
    const double theta = M_PI * i / rings;
    const double s = (i == 0 || i == rings) ? 0.0 : std::sin(theta), c = std::cos(theta);
    strip.push_back({radius * s, radius * c, s, c});
  }
  return MakeLathe({strip}, segments);
}

TriangleMesh MakeCylinderZ(double radius, double half_height, int segments) {
  CheckPositive(radius, "radius", "MakeCylinderZ");
  CheckPositive(half_height, "half_height", "MakeCylinderZ");
  if (segments < 3)
    throw std::invalid_argument("MakeCylinderZ: need segments >= 3, got " + std::to_string(segments));
  const double r = radius, h = half_height;
  return MakeLathe({{{0.0, -h, 0.0, -1.0}, {r, -h, 0.0, -1.0}},
                    {{r, -h, 1.0, 0.0}, {r, h, 1.0, 0.0}},
                    {{r, h, 0.0, 1.0}, {0.0, h, 0.0, 1.0}}},
                   segments);
}

TriangleMesh MakeCapsuleZ(double radius, double half_height, int segments, int cap_rings) {
  CheckPositive(radius, "radius", "MakeCapsuleZ");
  CheckPositive(half_height, "half_height", "MakeCapsuleZ");
  if (segments < 3 || cap_rings < 1) {
    throw std::invalid_argument("MakeCapsuleZ: need segments >= 3 and cap_rings >= 1, got segments = " +
                                std::to_string(segments) + ", cap_rings = " + std::to_string(cap_rings));
  }
  // One profile from the north pole to the south pole; the band between the two equator rows (z = +h and
  // z = -h) is the cylinder.
  std::vector<ProfileRow> strip;
  for (int hemisphere = 0; hemisphere < 2; ++hemisphere) {
    const double z0 = hemisphere == 0 ? half_height : -half_height;
    for (int k = 0; k <= cap_rings; ++k) {
      const double theta = 0.5 * M_PI * (hemisphere + static_cast<double>(k) / cap_rings);
      const bool pole = (hemisphere == 0 && k == 0) || (hemisphere == 1 && k == cap_rings);
      const bool equator = (hemisphere == 0 && k == cap_rings) || (hemisphere == 1 && k == 0);
      const double s = pole ? 0.0 : (equator ? 1.0 : std::sin(theta));
      const double c = equator ? 0.0 : std::cos(theta);
      strip.push_back({radius * s, z0 + radius * c, s, c});
    }
  }
  return MakeLathe({strip}, segments);
}

TriangleMesh LoadMesh(const std::string& path, double scale) {
  CheckPositive(scale, "scale", "LoadMesh");
  Assimp::Importer importer;
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  const aiScene* scene = importer.ReadFile(path, aiProcess_Triangulate | aiProcess_GenSmoothNormals |
                                                     aiProcess_JoinIdenticalVertices |
                                                     aiProcess_PreTransformVertices | aiProcess_SortByPType);
  if (scene == nullptr || scene->mRootNode == nullptr || (scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE) != 0) {
    throw DataError({path, 0, 0},
                    std::string("cannot load mesh (assimp: ") + importer.GetErrorString() + ")");
  }
  std::vector<TriangleMesh> parts;
  bool all_have_uvs = true;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* in = scene->mMeshes[m];
    if ((in->mPrimitiveTypes & aiPrimitiveType_TRIANGLE) == 0 || !in->HasNormals()) continue;
    TriangleMesh part;
    part.positions.reserve(in->mNumVertices);
    part.normals.reserve(in->mNumVertices);
    const bool has_uvs = in->HasTextureCoords(0);
    all_have_uvs = all_have_uvs && has_uvs;
    bool all_normals_valid = true;
    for (unsigned i = 0; i < in->mNumVertices; ++i) {
      const aiVector3D& p = in->mVertices[i];
      const aiVector3D& n = in->mNormals[i];
      part.positions.push_back(Eigen::Vector3d(p.x, p.y, p.z).cast<float>() * static_cast<float>(scale));
      const Eigen::Vector3f normal(n.x, n.y, n.z);
      const bool valid = normal.allFinite() && normal.norm() > 1e-12f;
      all_normals_valid = all_normals_valid && valid;
      part.normals.push_back(valid ? normal.normalized() : Eigen::Vector3f::UnitZ());
      if (has_uvs) part.uvs.emplace_back(in->mTextureCoords[0][i].x, in->mTextureCoords[0][i].y);
    }
    for (unsigned f = 0; f < in->mNumFaces; ++f) {
      const aiFace& face = in->mFaces[f];
      if (face.mNumIndices != 3) continue;
      part.indices.insert(part.indices.end(), face.mIndices, face.mIndices + 3);
    }
    // Files may carry zero normals (STL facets written as "facet normal 0 0 0"): then every triangle gets
    // its own vertices with the face normal of its winding.
    if (!all_normals_valid) part = FlatShaded(part);
    if (!part.indices.empty()) parts.push_back(std::move(part));
  }
  if (parts.empty()) throw DataError({path, 0, 0}, "mesh file holds no triangles");
  if (!all_have_uvs) {
    for (TriangleMesh& part : parts) part.uvs.clear();
  }
  return parts.size() == 1 ? std::move(parts[0]) : MergeMeshes(parts);
}

TriangleMesh TransformMesh(const TriangleMesh& mesh_B, const Eigen::Isometry3d& X_AB) {
  TriangleMesh mesh_A = mesh_B;
  const Eigen::Matrix3d R_AB = X_AB.linear();
  for (Eigen::Vector3f& p : mesh_A.positions) p = (X_AB * p.cast<double>()).cast<float>();
  for (Eigen::Vector3f& n : mesh_A.normals) n = (R_AB * n.cast<double>()).normalized().cast<float>();
  return mesh_A;
}

TriangleMesh MergeMeshes(const std::vector<TriangleMesh>& meshes) {
  TriangleMesh merged;
  bool all_have_uvs = !meshes.empty();
  for (const TriangleMesh& m : meshes) all_have_uvs = all_have_uvs && !m.uvs.empty();
  for (const TriangleMesh& m : meshes) {
    const uint32_t offset = static_cast<uint32_t>(merged.positions.size());
    merged.positions.insert(merged.positions.end(), m.positions.begin(), m.positions.end());
    merged.normals.insert(merged.normals.end(), m.normals.begin(), m.normals.end());
    if (all_have_uvs) merged.uvs.insert(merged.uvs.end(), m.uvs.begin(), m.uvs.end());
    for (uint32_t i : m.indices) merged.indices.push_back(offset + i);
  }
  return merged;
}

double SignedVolume(const TriangleMesh& mesh) {
  double six_volume = 0.0;
  for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
    const Eigen::Vector3d a = mesh.positions[mesh.indices[t]].cast<double>();
    const Eigen::Vector3d b = mesh.positions[mesh.indices[t + 1]].cast<double>();
    const Eigen::Vector3d c = mesh.positions[mesh.indices[t + 2]].cast<double>();
    six_volume += a.dot(b.cross(c));
  }
  return six_volume / 6.0;
}

}  // namespace difftop
