#include "envs/scene_renderer.h"

#include "core/paths.h"

namespace difftop {
namespace {

constexpr int kCylinderSegments = 48;

Eigen::Isometry3d PartPose(const ShapePart& part) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(part.position_m[0], part.position_m[1], part.position_m[2]);
  X.linear() = (Eigen::AngleAxisd(part.rpy_rad[2], Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(part.rpy_rad[1], Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(part.rpy_rad[0], Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  return X;
}

TriangleMesh Primitive(const std::string& shape, const std::array<double, 3>& size_m, double radius_m,
                       double height_m) {
  if (shape == "box") return MakeBox(0.5 * Eigen::Vector3d(size_m[0], size_m[1], size_m[2]));
  if (shape == "sphere") return MakeSphere(radius_m);
  if (shape == "cylinder") return MakeCylinderZ(radius_m, 0.5 * height_m, kCylinderSegments);
  return MakeCapsuleZ(radius_m, 0.5 * height_m);
}

}  // namespace

TriangleMesh MeshForShape(const ShapeConfig& shape) {
  if (shape.shape == "compound") {
    std::vector<TriangleMesh> parts;
    for (const ShapePart& p : shape.parts) {
      parts.push_back(TransformMesh(Primitive(p.shape, p.size_m, p.radius_m, p.height_m), PartPose(p)));
    }
    return MergeMeshes(parts);
  }
  if (shape.shape == "mesh") {
    return LoadMesh(ResolveAsset(shape.mesh, shape.source_dir), shape.mesh_scale);
  }
  return Primitive(shape.shape, shape.size_m, shape.radius_m, shape.height_m);
}

SceneRenderer::SceneRenderer(const RendererOptions& options) : renderer_(Renderer::Create(options)) {}

void SceneRenderer::SetScene(const Scene& scene) {
  renderer_->ClearScene();
  instances_.clear();
  std::map<std::string, int> textures;
  for (const Visual& v : scene.world().visuals()) {
    int mesh = -1;
    if (v.shape.shape == "mesh") {
      const std::string key = ResolveAsset(v.shape.mesh, v.shape.source_dir) + "@" + std::to_string(v.shape.mesh_scale);
      auto it = file_meshes_.find(key);
      if (it == file_meshes_.end()) it = file_meshes_.emplace(key, MeshForShape(v.shape)).first;
      mesh = renderer_->AddMesh(it->second);
    } else {
      mesh = renderer_->AddMesh(MeshForShape(v.shape));
    }
    Material material;
    material.rgba = v.rgba;
    if (!v.texture.empty()) {
      auto it = textures.find(v.texture);
      if (it == textures.end()) {
        it = textures.emplace(v.texture, renderer_->AddTexture(ResolveAsset(v.texture, v.shape.source_dir))).first;
      }
      material.texture = it->second;
    }
    instances_.push_back(renderer_->AddInstance(mesh, material, v.segmentation_id));
  }
}

void SceneRenderer::Render(const Scene& scene, const CameraConfig& camera, bool rgb, bool depth, bool segmentation,
                           CameraImage* out) {
  const World& world = scene.world();
  for (std::size_t i = 0; i < instances_.size(); ++i) {
    renderer_->SetPose(instances_[i], ToEigen(world.VisualPose(static_cast<int>(i))));
  }
  RenderSettings settings;
  settings.near_m = camera.near_m;
  settings.far_m = camera.far_m;
  settings.rgb = rgb;
  settings.depth = depth;
  settings.segmentation = segmentation;
  renderer_->Render(camera.intrinsics(), CameraPose(camera, scene.robot().X_WG()), settings, out);
  out->name = camera.name;
}

}  // namespace difftop
