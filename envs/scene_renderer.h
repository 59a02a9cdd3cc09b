#pragma once
/// Feeds a Scene's visuals (robot parts and objects, World::visuals()) to the Renderer and renders the
/// task's cameras. Meshes loaded from files are cached across episodes; GPU objects are rebuilt per
/// episode (Renderer::ClearScene), so nothing of one episode's scene leaks into the next.

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "envs/camera.h"
#include "envs/render/mesh.h"
#include "envs/render/renderer.h"
#include "envs/scene.h"

namespace difftop {

/// The render mesh of a shape, in the shape's frame (matches MakeCollisionShape's geometry).
TriangleMesh MeshForShape(const ShapeConfig& shape);

class SceneRenderer {
 public:
  explicit SceneRenderer(const RendererOptions& options);
  /// Uploads the scene's visuals; call after each Env::Reset built a new scene.
  void SetScene(const Scene& scene);
  /// Renders `camera` at the scene's current state.
  void Render(const Scene& scene, const CameraConfig& camera, bool rgb, bool depth, bool segmentation,
              CameraImage* out);

 private:
  std::unique_ptr<Renderer> renderer_;
  std::map<std::string, TriangleMesh> file_meshes_;  // cache of meshes loaded from files, by path+scale
  std::vector<int> instances_;                       // renderer instance per visual
};

}  // namespace difftop
