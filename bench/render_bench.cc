// Offscreen renderer timings: one frame with read-back, a tabletop of a textured table, 8 boxes and the
// Push-T block. Run: ./build/difftop_bench --benchmark_filter=render/
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
#include <stdexcept>

#include "core/paths.h"
#include "envs/render/mesh.h"
#include "envs/render/renderer.h"

namespace difftop {
namespace {

/// One renderer per process (its context stays current on the benchmark thread), or null after marking
/// the benchmark skipped if EGL is unavailable.
Renderer* SharedRendererOrSkip(benchmark::State& state) {
  try {
    static std::unique_ptr<Renderer> renderer = Renderer::Create();
    return renderer.get();
  } catch (const std::runtime_error& e) {
    state.SkipWithError(e.what());
    return nullptr;
  }
}

struct Tabletop {
  std::vector<int> movable;  // instances whose pose changes every frame
};

Tabletop BuildTabletop(Renderer* renderer) {
  renderer->ClearScene();
  Tabletop scene;
  const int checker = renderer->AddTexture(ResolveAsset("textures/checker.png"));
  const int table = renderer->AddInstance(renderer->AddMesh(MakeBox({0.4, 0.4, 0.02})),
                                          Material{{0.9f, 0.9f, 0.9f, 1}, checker}, 0);
  renderer->SetPose(table, Eigen::Isometry3d(Eigen::Translation3d(0, 0, -0.02)));
  const int box = renderer->AddMesh(MakeBox({0.025, 0.025, 0.025}));
  for (int i = 0; i < 8; ++i) {
    const float shade = 0.3f + 0.08f * i;
    scene.movable.push_back(renderer->AddInstance(box, Material{{shade, 0.2f, 1.0f - shade, 1}}, 1 + i));
  }
  const int t_block = renderer->AddMesh(LoadMesh(ResolveAsset("meshes/t_block.obj")));
  scene.movable.push_back(renderer->AddInstance(t_block, Material{{0.8f, 0.3f, 0.3f, 1}}, 9));
  return scene;
}

/// Moves the objects a little, as a control step would.
void MoveObjects(Renderer* renderer, const Tabletop& scene, int frame) {
  for (size_t i = 0; i < scene.movable.size(); ++i) {
    const double angle = 0.7 * i + 0.01 * frame;
    Eigen::Isometry3d X_WO = Eigen::Isometry3d::Identity();
    X_WO.linear() = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    X_WO.translation() = Eigen::Vector3d(0.2 * std::cos(angle), 0.2 * std::sin(angle), 0.025);
    renderer->SetPose(scene.movable[i], X_WO);
  }
}

void RenderFrames(benchmark::State& state, int size, bool rgb, bool segmentation) {
  Renderer* renderer = SharedRendererOrSkip(state);
  if (renderer == nullptr) return;
  const Tabletop scene = BuildTabletop(renderer);
  const Intrinsics K = Intrinsics::FromFov(size, size, 60.0);
  const Eigen::Isometry3d X_WC = LookAt({0.0, -0.45, 0.45}, {0.0, 0.0, 0.0});
  RenderSettings settings;
  settings.rgb = rgb;
  settings.segmentation = segmentation;
  CameraImage image;
  int frame = 0;
  for (auto _ : state) {
    MoveObjects(renderer, scene, frame++);
    renderer->Render(K, X_WC, settings, &image);
    benchmark::DoNotOptimize(image.depth_m.data());
  }
  state.SetLabel(renderer->description());
}

void RgbdFrame84(benchmark::State& state) { RenderFrames(state, 84, true, true); }
void RgbdFrame128(benchmark::State& state) { RenderFrames(state, 128, true, true); }
void DepthOnlyFrame84(benchmark::State& state) { RenderFrames(state, 84, false, false); }

/// An episode reset: ClearScene and rebuilding the tabletop (mesh loading, texture decoding, uploads).
void ResetScene(benchmark::State& state) {
  Renderer* renderer = SharedRendererOrSkip(state);
  if (renderer == nullptr) return;
  for (auto _ : state) benchmark::DoNotOptimize(BuildTabletop(renderer).movable.size());
}

/// Renderer::Create and destruction: EGL display, context, shader compilation.
void CreateRenderer(benchmark::State& state) {
  for (auto _ : state) {
    try {
      benchmark::DoNotOptimize(Renderer::Create().get());
    } catch (const std::runtime_error& e) {
      state.SkipWithError(e.what());
      return;
    }
  }
}

BENCHMARK(RgbdFrame84)->Name("render/rgbd_84x84")->Unit(benchmark::kMillisecond);
BENCHMARK(RgbdFrame128)->Name("render/rgbd_128x128")->Unit(benchmark::kMillisecond);
BENCHMARK(DepthOnlyFrame84)->Name("render/depth_only_84x84")->Unit(benchmark::kMillisecond);
BENCHMARK(ResetScene)->Name("render/reset_scene")->Unit(benchmark::kMillisecond);
BENCHMARK(CreateRenderer)->Name("render/create")->Unit(benchmark::kMillisecond)->Iterations(5);

}  // namespace
}  // namespace difftop
