// Env::RenderAll on an Env whose observation modes need no images (state only): the renderer is made
// on first use and must start from the current scene, also in the first episode.
#include <gtest/gtest.h>

#include <algorithm>

#include "envs/env.h"

namespace difftop {
namespace {

// A task with one red box on the table, in front of a camera looking straight down.
class BoxTask : public Task {
 public:
  explicit BoxTask(const TaskConfig& config) : Task(config) {}
  void BuildScene(Scene* scene, Rng* /*rng*/) override {
    for (const ObjectConfig& o : config().objects) scene->AddObject(o);
  }
  bool Success(const Scene& /*scene*/) const override { return false; }
  Eigen::VectorXf PrivilegedState(const Scene& scene) const override {
    return scene.X_WO("box").translation().cast<float>();
  }
  std::unique_ptr<Expert> MakeExpert() const override { return nullptr; }
};

TaskConfig BoxConfig() {
  TaskConfig config;
  config.name = "box";
  ObjectConfig box;
  box.name = "box";
  box.geometry.size_m = {0.1, 0.1, 0.1};
  box.position_m = {0.0, 0.0, 0.05};
  config.objects.push_back(box);
  CameraConfig camera;
  camera.name = "top";
  camera.width = 32;
  camera.height = 32;
  camera.position_m = {0.0, 0.0, 0.6};
  camera.look_at_m = {0.0, 0.0, 0.0};
  camera.up = {1.0, 0.0, 0.0};
  config.cameras.push_back(camera);
  config.robot.home_position_m = {0.3, 0.3, 0.3};  // out of the way of the box
  return config;
}

int BoxPixels(const Env& env, const CameraImage& view) {
  const std::vector<std::string> names = env.segmentation_names();
  const int id = static_cast<int>(std::find(names.begin(), names.end(), "box") - names.begin());
  return static_cast<int>(std::count(view.segmentation.begin(), view.segmentation.end(), id));
}

TEST(EnvRenderAll, StateOnlyEnvRendersTheCurrentSceneFromTheFirstEpisode) {
  Env env(std::make_unique<BoxTask>(BoxConfig()), EnvOptions{});
  try {
    env.Reset(0);
    const std::vector<CameraImage> first = env.RenderAll();
    ASSERT_EQ(first.size(), 1u);
    // The box's top face, 0.5 m from the camera: 0.1 m * fy / 0.5 m = 6.1 pixels a side (fy = 16 /
    // tan(27.5 deg) = 30.7), so about 37 pixels.
    const Intrinsics k = first[0].intrinsics;
    const double side_px = 0.1 * k.fy / 0.5;
    EXPECT_NEAR(BoxPixels(env, first[0]), side_px * side_px, 10.0);
    env.Reset(1);
    EXPECT_EQ(BoxPixels(env, env.RenderAll()[0]), BoxPixels(env, first[0]));
  } catch (const std::runtime_error& e) {
    GTEST_SKIP() << "no EGL/OpenGL context: " << e.what();
  }
}

}  // namespace
}  // namespace difftop
