#include <BulletCollision/NarrowPhaseCollision/btRaycastCallback.h>
#include <btBulletCollisionCommon.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <thread>

#include "core/errors.h"
#include "core/paths.h"
#include "core/sanitizers.h"
#include "envs/render/mesh.h"
#include "envs/render/renderer.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;

/// One renderer for the whole suite (creating a context costs ~0.1 s); each test starts from an empty
/// scene.
class RenderTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    try {
      renderer_ = Renderer::Create();
      std::printf("renderer: %s\n", renderer_->description().c_str());
    } catch (const std::runtime_error& e) {
      skip_reason_ = e.what();
      std::fprintf(stderr, "Renderer::Create failed, skipping the renderer tests:\n%s\n", e.what());
    }
  }
  static void TearDownTestSuite() { renderer_.reset(); }
  void SetUp() override {
    if (renderer_ == nullptr) GTEST_SKIP() << "no EGL/OpenGL context: " << skip_reason_;
    renderer_->ClearScene();
  }

  static std::unique_ptr<Renderer> renderer_;
  static std::string skip_reason_;
};
std::unique_ptr<Renderer> RenderTest::renderer_;
std::string RenderTest::skip_reason_;

btTransform ToBullet(const Eigen::Isometry3d& X) {
  const Eigen::Matrix3d& R = X.linear();
  const Eigen::Vector3d& p = X.translation();
  return btTransform(
      btMatrix3x3(R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2)),
      btVector3(p.x(), p.y(), p.z()));
}

Eigen::Isometry3d Pose(const Eigen::Vector3d& p, double angle, const Eigen::Vector3d& axis) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  X.translation() = p;
  return X;
}

/// A static Bullet collision world (no dynamics) for ray casts.
class BulletScene {
 public:
  BulletScene() : dispatcher_(&config_), world_(&dispatcher_, &broadphase_, &config_) {}
  ~BulletScene() {
    for (auto& object : objects_) world_.removeCollisionObject(object.get());
  }

  void Add(std::unique_ptr<btCollisionShape> shape, const Eigen::Isometry3d& X_WO, int id) {
    auto object = std::make_unique<btCollisionObject>();
    object->setCollisionShape(shape.get());
    object->setWorldTransform(ToBullet(X_WO));
    object->setUserIndex(id);
    world_.addCollisionObject(object.get());
    shapes_.push_back(std::move(shape));
    objects_.push_back(std::move(object));
  }

  /// A static concave mesh shape made of the same triangles.
  void AddMesh(const TriangleMesh& mesh, const Eigen::Isometry3d& X_WO, int id) {
    auto triangles = std::make_unique<btTriangleMesh>();
    for (int t = 0; t < mesh.num_triangles(); ++t) {
      const auto v = [&](int k) {
        const Eigen::Vector3f& p = mesh.positions[mesh.indices[3 * t + k]];
        return btVector3(p.x(), p.y(), p.z());
      };
      triangles->addTriangle(v(0), v(1), v(2));
    }
    Add(std::make_unique<btBvhTriangleMeshShape>(triangles.get(), true), X_WO, id);
    triangle_meshes_.push_back(std::move(triangles));
  }

  struct Hit {
    bool hit = false;
    double fraction = 1.0;
    int id = -1;
  };
  Hit RayCast(const Eigen::Vector3d& from, const Eigen::Vector3d& to) const {
    const btVector3 a(from.x(), from.y(), from.z()), b(to.x(), to.y(), to.z());
    btCollisionWorld::ClosestRayResultCallback callback(a, b);
    // Bullet's default ray-vs-convex test (the sub-simplex convex cast) stops up to ~13 mm short on the
    // 1 m ground box; the GJK convex cast is exact to float precision.
    callback.m_flags |= btTriangleRaycastCallback::kF_UseGjkConvexCastRaytest;
    world_.rayTest(a, b, callback);
    if (!callback.hasHit()) return {};
    return {true, callback.m_closestHitFraction, callback.m_collisionObject->getUserIndex()};
  }

 private:
  btDefaultCollisionConfiguration config_;
  btCollisionDispatcher dispatcher_;
  btDbvtBroadphase broadphase_;
  btCollisionWorld world_;
  std::vector<std::unique_ptr<btCollisionShape>> shapes_;
  std::vector<std::unique_ptr<btTriangleMesh>> triangle_meshes_;
  std::vector<std::unique_ptr<btCollisionObject>> objects_;
};

// Segmentation ids of the test scene.
constexpr int kGround = 1, kBoxA = 2, kBoxB = 3, kCylinder = 4, kMug = 5, kSphere = 6, kCapsule = 7;
constexpr double kBulletMargin = 1e-4;  // rounds convex edges by 0.1 mm only

/// The same tabletop in the renderer and (if `bullet` is not null) in Bullet: a ground box, two rotated
/// boxes, a tilted cylinder, the mug mesh, a sphere and a capsule.
void BuildScene(Renderer* renderer, BulletScene* bullet) {
  const auto add = [&](const TriangleMesh& mesh, const Eigen::Vector4f& rgba, const Eigen::Isometry3d& X_WO,
                       int id) {
    const int instance = renderer->AddInstance(renderer->AddMesh(mesh), Material{rgba}, id);
    renderer->SetPose(instance, X_WO);
  };
  const Eigen::Isometry3d X_ground = Pose({0, 0, -0.02}, 0.0, Eigen::Vector3d::UnitZ());
  const Eigen::Isometry3d X_a = Pose({-0.12, 0.05, 0.05}, 0.5, {1, 1, 0.3});
  const Eigen::Isometry3d X_b = Pose({0.1, 0.12, 0.06}, 1.1, {0.2, -1, 0.5});
  const Eigen::Isometry3d X_cylinder = Pose({0.0, -0.1, 0.06}, 0.4, {1, 0, 0});
  const Eigen::Isometry3d X_mug = Pose({0.16, -0.06, 0.0}, 2.0, {0, 0, 1});
  const Eigen::Isometry3d X_sphere = Pose({-0.1, -0.13, 0.03}, 0.3, {0, 1, 0});
  const Eigen::Isometry3d X_capsule = Pose({-0.2, 0.2, 0.06}, 1.2, {0, 1, 0.2});
  const TriangleMesh mug = LoadMesh(ResolveAsset("meshes/mug.obj"));
  const TriangleMesh cylinder = MakeCylinderZ(0.03, 0.06, 64);
  add(MakeBox({0.5, 0.5, 0.02}), {0.6f, 0.6f, 0.6f, 1}, X_ground, kGround);
  add(MakeBox({0.06, 0.04, 0.03}), {1, 0, 0, 1}, X_a, kBoxA);
  add(MakeBox({0.05, 0.05, 0.05}), {0, 1, 0, 1}, X_b, kBoxB);
  add(cylinder, {0, 0, 1, 1}, X_cylinder, kCylinder);
  add(mug, {1, 1, 0, 1}, X_mug, kMug);
  add(MakeSphere(0.03, 24, 48), {1, 0, 1, 1}, X_sphere, kSphere);
  add(MakeCapsuleZ(0.02, 0.04, 48, 12), {0, 1, 1, 1}, X_capsule, kCapsule);
  if (bullet == nullptr) return;
  const auto with_margin = [](btCollisionShape* shape) {
    shape->setMargin(kBulletMargin);
    return std::unique_ptr<btCollisionShape>(shape);
  };
  bullet->Add(with_margin(new btBoxShape(btVector3(0.5, 0.5, 0.02))), X_ground, kGround);
  bullet->Add(with_margin(new btBoxShape(btVector3(0.06, 0.04, 0.03))), X_a, kBoxA);
  bullet->Add(with_margin(new btBoxShape(btVector3(0.05, 0.05, 0.05))), X_b, kBoxB);
  // The cylinder enters Bullet as the triangle mesh of MakeCylinderZ: btCylinderShapeZ's ray test (either
  // convex cast, or a btConvexHullShape of the same points) misses rays up to ~1 mm inside its silhouette
  // and on its cap seen at a grazing angle, about 90 of the 16384 pixels here. The builder's match with
  // btCylinderShapeZ is checked exactly in render_mesh_test.cc (support functions).
  bullet->AddMesh(cylinder, X_cylinder, kCylinder);
  bullet->AddMesh(mug, X_mug, kMug);
  bullet->Add(std::make_unique<btSphereShape>(0.03), X_sphere, kSphere);
  bullet->Add(std::make_unique<btCapsuleShapeZ>(0.02, 0.08), X_capsule, kCapsule);
}

/// The camera of the ray-cast tests: 128x128, looking down at the table at about 40 degrees, with the far
/// edge of the table and the space beyond it in the top rows.
Intrinsics TestIntrinsics() { return Intrinsics::FromFov(128, 128, 60.0); }
Eigen::Isometry3d TestCameraPose() { return LookAt({0.05, -0.55, 0.45}, {0.0, 0.0, 0.03}); }

/// Unit-z ray direction through pixel (u, v)'s centre, in the camera frame.
Eigen::Vector3d PixelRay_C(const Intrinsics& K, int u, int v) {
  return {(u + 0.5 - K.cx) / K.fx, (v + 0.5 - K.cy) / K.fy, 1.0};
}

TEST_F(RenderTest, DepthAndSegmentationAgreeWithBulletRayCasts) {
  BulletScene bullet;
  BuildScene(renderer_.get(), &bullet);
  const Intrinsics K = TestIntrinsics();
  const Eigen::Isometry3d X_WC = TestCameraPose();
  CameraImage image;
  renderer_->Render(K, X_WC, RenderSettings{}, &image);
  ASSERT_EQ(image.depth_m.size(), 128u * 128u);
  ASSERT_EQ(image.segmentation.size(), 128u * 128u);

  // Tolerance 1 mm + 0.1% of the depth. Bullet's ray test against convex shapes (GJK convex cast) stops
  // within 1 mm of the surface, measured along the normal, so its spheres and box edges are off by up to
  // a few mm on some pixels; the renderer's own error is 1e-5 * z plus the tessellation error (sphere
  // 0.13 mm, capsule 0.09 mm). Against Bullet's exact ray tests (triangle meshes: the mug and the
  // cylinder; the ground box's large faces) the agreement must be within 2e-5 * z.
  const double kRayLength_m = 3.0;
  int depth_agree = 0, segmentation_agree = 0, misses = 0, pixels = 0, exact_pixels = 0;
  double max_error_m = 0.0, max_exact_relative_error = 0.0;
  std::map<int, int> pixels_per_id;
  for (int v = 0; v < K.height; ++v) {
    for (int u = 0; u < K.width; ++u, ++pixels) {
      const Eigen::Vector3d to = X_WC * (kRayLength_m * PixelRay_C(K, u, v));
      const BulletScene::Hit hit = bullet.RayCast(X_WC.translation(), to);
      const float depth = image.depth_m[v * K.width + u];
      const int id = image.segmentation[v * K.width + u];
      if (hit.hit) {
        const double z = hit.fraction * kRayLength_m;  // the ray's z grows from 0 to kRayLength_m
        const double error = std::abs(depth - z);
        if (std::isfinite(depth) && error <= 1e-3 + 1e-3 * z) {
          ++depth_agree;
          max_error_m = std::max(max_error_m, error);
        }
        if ((hit.id == kMug || hit.id == kCylinder || hit.id == kGround) && id == hit.id) {
          max_exact_relative_error = std::max(max_exact_relative_error, error / z);
          ++exact_pixels;
        }
        segmentation_agree += id == hit.id;
        ++pixels_per_id[hit.id];
      } else {
        ++misses;
        depth_agree += std::isinf(depth) && depth > 0;
        segmentation_agree += id == -1;
      }
    }
  }
  std::printf(
      "depth agrees on %d / %d pixels (max error %.3g mm), segmentation on %d; %d rays miss; "
      "max relative error on %d exactly ray-cast pixels %.3g\n",
      depth_agree, pixels, 1e3 * max_error_m, segmentation_agree, misses, exact_pixels,
      max_exact_relative_error);
  EXPECT_GE(depth_agree, 0.995 * pixels);
  EXPECT_GE(segmentation_agree, 0.995 * pixels);
  EXPECT_LE(max_exact_relative_error, 2e-5);
  EXPECT_GT(exact_pixels, 8000);
  // The comparison covers misses and every object.
  EXPECT_GT(misses, 500);
  for (int id : {kGround, kBoxA, kBoxB, kCylinder, kMug, kSphere, kCapsule}) {
    EXPECT_GT(pixels_per_id[id], 40) << "object " << id << " is barely visible";
  }
}

TEST_F(RenderTest, DepthIsExactForAPlaneWithinTheHeaderBound) {
  // The top face of a large box (z = 0) seen at a grazing angle, with off-centre intrinsics: the rendered
  // depth at each pixel centre equals the ray-plane intersection within 1e-5 * z (renderer.h).
  const int box = renderer_->AddMesh(MakeBox({2.0, 2.0, 0.1}));
  renderer_->SetPose(renderer_->AddInstance(box, Material{}, 3), Pose({0.3, 0.2, -0.1}, 0.0, {0, 0, 1}));
  Intrinsics K;
  K.width = 96;
  K.height = 72;
  K.fx = 70.0;
  K.fy = 80.0;
  K.cx = 41.3;
  K.cy = 30.7;
  const Eigen::Isometry3d X_WC = LookAt({0.1, -0.4, 0.3}, {0.2, 0.6, 0.0});
  CameraImage image;
  renderer_->Render(K, X_WC, RenderSettings{}, &image);
  int checked = 0, sky = 0;
  double max_relative_error = 0.0;
  for (int v = 0; v < K.height; ++v) {
    for (int u = 0; u < K.width; ++u) {
      const Eigen::Vector3d d_W = X_WC.linear() * PixelRay_C(K, u, v);
      const float depth = image.depth_m[v * K.width + u];
      const double z = -X_WC.translation().z() / d_W.z();  // ray parameter = camera z, as d_C.z() = 1
      const Eigen::Vector3d p_W = X_WC.translation() + z * d_W;
      const bool inside = std::abs(p_W.x() - 0.3) < 1.95 && std::abs(p_W.y() - 0.2) < 1.95;
      if (d_W.z() < 0.0 && inside && z < 9.5) {
        ASSERT_TRUE(std::isfinite(depth)) << "pixel " << u << ", " << v;
        max_relative_error = std::max(max_relative_error, std::abs(depth - z) / z);
        EXPECT_EQ(image.segmentation[v * K.width + u], 3);
        ++checked;
      } else if (d_W.z() > 0.0) {
        EXPECT_TRUE(std::isinf(depth) && depth > 0) << "pixel " << u << ", " << v;
        EXPECT_EQ(image.segmentation[v * K.width + u], -1);
        ++sky;
      }
    }
  }
  std::printf("plane: %d pixels, max relative depth error %.3g; %d sky pixels\n", checked, max_relative_error,
              sky);
  EXPECT_GT(checked, K.width * K.height / 3);
  EXPECT_GT(sky, K.width * 5);
  EXPECT_LE(max_relative_error, 1e-5);
}

TEST_F(RenderTest, ReRenderingIsByteIdenticalAndDoesNotReallocate) {
  BuildScene(renderer_.get(), nullptr);
  CameraImage first, second;
  renderer_->Render(TestIntrinsics(), TestCameraPose(), RenderSettings{}, &first);
  const uint8_t* rgb = first.rgb.data();
  const float* depth = first.depth_m.data();
  const int32_t* segmentation = first.segmentation.data();
  second = first;
  renderer_->Render(TestIntrinsics(), TestCameraPose(), RenderSettings{}, &first);
  EXPECT_EQ(first.rgb.data(), rgb);
  EXPECT_EQ(first.depth_m.data(), depth);
  EXPECT_EQ(first.segmentation.data(), segmentation);
  EXPECT_EQ(first.rgb, second.rgb);
  EXPECT_EQ(0,
            std::memcmp(first.depth_m.data(), second.depth_m.data(), first.depth_m.size() * sizeof(float)));
  EXPECT_EQ(first.segmentation, second.segmentation);

  // A fresh scene built the same way, and a second renderer, give the same bytes.
  renderer_->ClearScene();
  BuildScene(renderer_.get(), nullptr);
  CameraImage rebuilt;
  renderer_->Render(TestIntrinsics(), TestCameraPose(), RenderSettings{}, &rebuilt);
  EXPECT_EQ(rebuilt.rgb, second.rgb);
  EXPECT_EQ(
      0, std::memcmp(rebuilt.depth_m.data(), second.depth_m.data(), rebuilt.depth_m.size() * sizeof(float)));
  EXPECT_EQ(rebuilt.segmentation, second.segmentation);
  std::unique_ptr<Renderer> other = Renderer::Create();
  BuildScene(other.get(), nullptr);
  CameraImage from_other;
  other->Render(TestIntrinsics(), TestCameraPose(), RenderSettings{}, &from_other);
  EXPECT_EQ(from_other.rgb, second.rgb);
  EXPECT_EQ(from_other.segmentation, second.segmentation);
  // Back to the first renderer on the same thread: it makes its own context current again, and it keeps
  // working after the other one (on the same EGL display) is destroyed.
  renderer_->Render(TestIntrinsics(), TestCameraPose(), RenderSettings{}, &rebuilt);
  EXPECT_EQ(rebuilt.rgb, second.rgb);
  other.reset();
  renderer_->Render(TestIntrinsics(), TestCameraPose(), RenderSettings{}, &rebuilt);
  EXPECT_EQ(rebuilt.rgb, second.rgb);
  EXPECT_EQ(rebuilt.segmentation, second.segmentation);
}

TEST_F(RenderTest, OneRendererPerThreadGivesTheSameImages) {
  BuildScene(renderer_.get(), nullptr);
  CameraImage reference;
  renderer_->Render(TestIntrinsics(), TestCameraPose(), RenderSettings{}, &reference);
  std::vector<CameraImage> images(2);
  std::vector<std::thread> workers;
  for (CameraImage& image : images) {
    workers.emplace_back([&image] {
      std::unique_ptr<Renderer> renderer = Renderer::Create();
      BuildScene(renderer.get(), nullptr);
      for (int i = 0; i < 3; ++i)
        renderer->Render(TestIntrinsics(), TestCameraPose(), RenderSettings{}, &image);
    });
  }
  for (std::thread& worker : workers) worker.join();
  for (const CameraImage& image : images) {
    EXPECT_EQ(image.rgb, reference.rgb);
    EXPECT_EQ(image.segmentation, reference.segmentation);
    EXPECT_EQ(0, std::memcmp(image.depth_m.data(), reference.depth_m.data(),
                             reference.depth_m.size() * sizeof(float)));
  }
}

TEST_F(RenderTest, RequestedChannelsOnlyAndTheSameDepthAlone) {
  BuildScene(renderer_.get(), nullptr);
  CameraImage all, depth_only;
  renderer_->Render(TestIntrinsics(), TestCameraPose(), RenderSettings{}, &all);
  RenderSettings settings;
  settings.rgb = false;
  settings.segmentation = false;
  depth_only.rgb.assign(5, 1);
  renderer_->Render(TestIntrinsics(), TestCameraPose(), settings, &depth_only);
  EXPECT_TRUE(depth_only.rgb.empty());
  EXPECT_TRUE(depth_only.segmentation.empty());
  ASSERT_EQ(depth_only.depth_m.size(), all.depth_m.size());
  EXPECT_EQ(0,
            std::memcmp(depth_only.depth_m.data(), all.depth_m.data(), all.depth_m.size() * sizeof(float)));
  EXPECT_EQ(depth_only.intrinsics.width, 128);
  EXPECT_TRUE(depth_only.X_WC.matrix() == TestCameraPose().matrix());
}

TEST_F(RenderTest, RedBoxIsRedWhereSegmentationSaysItIs) {
  BuildScene(renderer_.get(), nullptr);
  CameraImage image;
  RenderSettings settings;
  settings.background_rgb = Eigen::Vector3d(0.0, 0.0, 1.0);
  renderer_->Render(TestIntrinsics(), TestCameraPose(), settings, &image);
  int red = 0, background = 0;
  for (size_t i = 0; i < image.segmentation.size(); ++i) {
    const uint8_t r = image.rgb[3 * i], g = image.rgb[3 * i + 1], b = image.rgb[3 * i + 2];
    if (image.segmentation[i] == kBoxA) {
      EXPECT_GE(r, 60);
      EXPECT_EQ(g, 0);
      EXPECT_EQ(b, 0);
      ++red;
    } else if (image.segmentation[i] == -1) {
      EXPECT_EQ(r, 0);
      EXPECT_EQ(g, 0);
      EXPECT_EQ(b, 255);
      ++background;
    }
  }
  EXPECT_GT(red, 40);
  EXPECT_GT(background, 500);
}

TEST_F(RenderTest, LambertShadingFollowsTheLight) {
  // A box seen from above, lit straight down: its top face gets ambient + diffuse, its colour scaled.
  const int box = renderer_->AddInstance(renderer_->AddMesh(MakeBox({0.1, 0.1, 0.1})),
                                         Material{{0.5f, 1.0f, 0.25f, 1}}, 0);
  renderer_->SetPose(box, Pose({0, 0, -0.1}, 0.0, {0, 0, 1}));
  RenderSettings settings;
  settings.light_direction_W = Eigen::Vector3d(0, 0, -2);
  settings.ambient = 0.2;
  settings.diffuse = 0.6;
  CameraImage image;
  const Intrinsics K = Intrinsics::FromFov(32, 32, 40.0);
  renderer_->Render(K, LookAt({0, 0, 0.5}, {0, 0, 0}, {0, 1, 0}), settings, &image);
  const uint8_t* centre = &image.rgb[3 * (16 * 32 + 16)];
  EXPECT_NEAR(centre[0], 0.8 * 0.5 * 255, 1.0);
  EXPECT_NEAR(centre[1], 0.8 * 1.0 * 255, 1.0);
  EXPECT_NEAR(centre[2], 0.8 * 0.25 * 255, 1.0);
  // Lit from below, the top face gets the ambient term only.
  settings.light_direction_W = Eigen::Vector3d(0, 0, 1);
  renderer_->Render(K, LookAt({0, 0, 0.5}, {0, 0, 0}, {0, 1, 0}), settings, &image);
  EXPECT_NEAR(centre[0], 0.2 * 0.5 * 255, 1.0);
  EXPECT_NEAR(centre[1], 0.2 * 1.0 * 255, 1.0);
}

TEST_F(RenderTest, TextureOrientationFollowsObjUvs) {
  // uv_quadrants.png: red top-left, green top-right, blue bottom-left, white bottom-right. MakeBox's +z
  // face has u along +x and v along +y, so seen from above with +y up the image shows the PNG as is.
  const int texture = renderer_->AddTexture(ResolveAsset("textures/uv_quadrants.png"));
  const int box = renderer_->AddInstance(renderer_->AddMesh(MakeBox({0.1, 0.1, 0.01})),
                                         Material{{1, 1, 1, 1}, texture}, 0);
  renderer_->SetPose(box, Pose({0, 0, -0.01}, 0.0, {0, 0, 1}));
  RenderSettings settings;
  settings.light_direction_W = Eigen::Vector3d(0, 0, -1);
  settings.ambient = 0.0;
  settings.diffuse = 1.0;
  CameraImage image;
  const Intrinsics K = Intrinsics::FromFov(64, 64, 30.0);
  renderer_->Render(K, LookAt({0, 0, 0.5}, {0, 0, 0}, {0, 1, 0}), settings, &image);
  const auto pixel = [&](int u, int v) {
    const uint8_t* p = &image.rgb[3 * (v * 64 + u)];
    return Eigen::Vector3i(p[0], p[1], p[2]);
  };
  // The face spans about +-27 pixels around the centre; sample the quadrant centres.
  EXPECT_EQ(pixel(18, 18), Eigen::Vector3i(255, 0, 0));
  EXPECT_EQ(pixel(45, 18), Eigen::Vector3i(0, 255, 0));
  EXPECT_EQ(pixel(18, 45), Eigen::Vector3i(0, 0, 255));
  EXPECT_EQ(pixel(45, 45), Eigen::Vector3i(255, 255, 255));
}

TEST_F(RenderTest, CheckerTextureModulatesTheColour) {
  const int texture = renderer_->AddTexture(ResolveAsset("textures/checker.png"));
  const int mesh = renderer_->AddMesh(MakeBox({0.2, 0.2, 0.01}));
  const int plain = renderer_->AddInstance(mesh, Material{{1, 1, 1, 1}}, 0);
  const int textured = renderer_->AddInstance(mesh, Material{{1, 1, 1, 1}, texture}, 1);
  renderer_->SetPose(plain, Pose({-0.25, 0, 0}, 0.0, {0, 0, 1}));
  renderer_->SetPose(textured, Pose({0.25, 0, 0}, 0.0, {0, 0, 1}));
  CameraImage image;
  renderer_->Render(Intrinsics::FromFov(96, 48, 60.0), LookAt({0, 0, 0.8}, {0, 0, 0}, {0, 1, 0}),
                    RenderSettings{}, &image);
  std::map<int, std::set<int>> reds;
  for (size_t i = 0; i < image.segmentation.size(); ++i) {
    if (image.segmentation[i] >= 0) reds[image.segmentation[i]].insert(image.rgb[3 * i]);
  }
  EXPECT_EQ(reds[0].size(), 1u) << "an untextured flat face has one colour";
  ASSERT_FALSE(reds[1].empty());
  EXPECT_GE(*reds[1].rbegin() - *reds[1].begin(), 60) << "the checker shows dark and light tiles";
}

TEST_F(RenderTest, HiddenInstancesDisappear) {
  BuildScene(renderer_.get(), nullptr);
  renderer_->SetVisible(kMug - 1, false);  // instances are numbered in BuildScene's order from 0
  CameraImage image;
  renderer_->Render(TestIntrinsics(), TestCameraPose(), RenderSettings{}, &image);
  EXPECT_EQ(std::count(image.segmentation.begin(), image.segmentation.end(), kMug), 0);
  renderer_->SetVisible(kMug - 1, true);
  renderer_->Render(TestIntrinsics(), TestCameraPose(), RenderSettings{}, &image);
  EXPECT_GT(std::count(image.segmentation.begin(), image.segmentation.end(), kMug), 40);
}

long ResidentBytes() {
  std::ifstream statm("/proc/self/statm");
  long pages = 0, resident = 0;
  statm >> pages >> resident;
  return resident * sysconf(_SC_PAGESIZE);
}

TEST_F(RenderTest, ClearSceneFreesGpuMemoryAcrossManyResets) {
#ifdef DIFFTOP_ASAN
  GTEST_SKIP() << "built with AddressSanitizer, whose quarantine of freed blocks grows resident memory";
#endif
  // ~0.5 MB of vertex and index data per reset (~0.46 MB more resident memory per leaked reset, measured
  // by disabling ClearScene's deletions): 100 leaked resets would add ~46 MB.
  const TriangleMesh big = MakeSphere(0.05, 64, 128);
  const std::string checker = ResolveAsset("textures/checker.png");
  CameraImage image;
  const auto episode = [&] {
    renderer_->ClearScene();
    EXPECT_EQ(renderer_->AddMesh(big), 0);
    EXPECT_EQ(renderer_->AddTexture(checker), 0);
    renderer_->SetPose(renderer_->AddInstance(0, Material{{1, 1, 1, 1}, 0}, 0),
                       Pose({0, 0, 0}, 0, {0, 0, 1}));
    renderer_->Render(Intrinsics::FromFov(32, 32, 60.0), LookAt({0.3, 0, 0}, {0, 0, 0}), RenderSettings{},
                      &image);
  };
  for (int i = 0; i < 20; ++i) episode();
  const long before = ResidentBytes();
  for (int i = 0; i < 100; ++i) episode();
  const long growth = ResidentBytes() - before;
  std::printf("resident memory growth over 100 resets: %.1f MB\n", growth / 1e6);
  EXPECT_LT(growth, 20'000'000);
  EXPECT_GT(std::count(image.segmentation.begin(), image.segmentation.end(), 0), 40);
}

TEST_F(RenderTest, MissingOrUnreadableTextureNamesThePath) {
  try {
    renderer_->AddTexture("/nonexistent/difftop/no_such_texture.png");
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_THAT(e.what(), HasSubstr("/nonexistent/difftop/no_such_texture.png: cannot read PNG texture"));
  }
  const std::string not_png = ResolveAsset("meshes/t_block.obj");
  try {
    renderer_->AddTexture(not_png);
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_THAT(e.what(), HasSubstr(not_png + ": cannot read PNG texture (libpng: "));
  }
}

TEST_F(RenderTest, BadIdsAndSizesThrowInvalidArgument) {
  const int box = renderer_->AddMesh(MakeBox({0.1, 0.1, 0.1}));
  TriangleMesh no_uvs = MakeBox({0.1, 0.1, 0.1});
  no_uvs.uvs.clear();
  const int plain = renderer_->AddMesh(no_uvs);
  const int texture = renderer_->AddTexture(ResolveAsset("textures/checker.png"));
  EXPECT_THROW(renderer_->AddInstance(box + 5, Material{}, 0), std::invalid_argument);
  EXPECT_THROW(renderer_->AddInstance(box, Material{{1, 1, 1, 1}, texture + 1}, 0), std::invalid_argument);
  try {
    renderer_->AddInstance(plain, Material{{1, 1, 1, 1}, texture}, 0);
    FAIL() << "expected invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("has no uvs"));
  }
  EXPECT_THROW(renderer_->SetPose(0, Eigen::Isometry3d::Identity()), std::invalid_argument);
  EXPECT_THROW(renderer_->SetVisible(-1, true), std::invalid_argument);
  TriangleMesh broken = MakeBox({0.1, 0.1, 0.1});
  broken.indices.back() = 1000;
  EXPECT_THROW(renderer_->AddMesh(broken), std::invalid_argument);
  CameraImage image;
  EXPECT_THROW(renderer_->Render(Intrinsics::FromFov(0, 10, 60.0), TestCameraPose(), {}, &image),
               std::invalid_argument);
  RenderSettings bad_clip;
  bad_clip.near_m = 1.0;
  bad_clip.far_m = 0.5;
  EXPECT_THROW(renderer_->Render(TestIntrinsics(), TestCameraPose(), bad_clip, &image),
               std::invalid_argument);
  EXPECT_THROW(renderer_->Render(Intrinsics::FromFov(100000, 10, 60.0), TestCameraPose(), {}, &image),
               std::invalid_argument);
}

/// Sets (or, with nullptr, unsets) an environment variable for one scope, restoring it afterwards.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    if (value != nullptr) {
      setenv(name, value, 1);
    } else {
      unsetenv(name);
    }
  }
  ~ScopedEnv() {
    if (old_) {
      setenv(name_.c_str(), old_->c_str(), 1);
    } else {
      unsetenv(name_.c_str());
    }
  }

 private:
  std::string name_;
  std::optional<std::string> old_;
};

TEST(RendererOptions, InvalidPlatformIsReportedWithTheValidOnes) {
  const ScopedEnv no_override("DIFFTOP_EGL_PLATFORM", nullptr);
  RendererOptions options;
  std::string error;
  EXPECT_TRUE(options.IsValid(&error));
  options.egl_platform = "x11";
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_THAT(error, HasSubstr("'x11' is not one of: auto, surfaceless, device"));
  EXPECT_THROW(Renderer::Create(options), std::runtime_error);
}

TEST(RendererOptions, EnvironmentVariableOverridesThePlatform) {
  const ScopedEnv wayland("DIFFTOP_EGL_PLATFORM", "wayland");
  try {
    Renderer::Create();
    FAIL() << "expected runtime_error";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("'wayland' is not one of"));
    EXPECT_THAT(e.what(), HasSubstr("$DIFFTOP_EGL_PLATFORM"));
  }
}

TEST(RendererOptions, ExplicitPlatformIsTheOnlyOneTried) {
  const ScopedEnv no_override("DIFFTOP_EGL_PLATFORM", nullptr);
  RendererOptions surfaceless;
  surfaceless.egl_platform = "surfaceless";
  RendererOptions device;
  device.egl_platform = "device";
  for (const RendererOptions& options : {surfaceless, device}) {
    const std::string expected = "EGL " + options.egl_platform;
    try {
      EXPECT_THAT(Renderer::Create(options)->description(), ::testing::StartsWith(expected));
    } catch (const std::runtime_error& e) {
      // Not available here: then the message lists only attempts on that platform.
      EXPECT_THAT(e.what(), HasSubstr("egl_platform '" + options.egl_platform + "'"));
      EXPECT_THAT(e.what(), ::testing::Not(HasSubstr(options.egl_platform == "device" ? "  - surfaceless"
                                                                                      : "  - device")));
    }
  }
}

TEST(RendererOptions, DeviceIndexOutOfRangeSaysWhatWasTried) {
  const ScopedEnv no_override("DIFFTOP_EGL_PLATFORM", nullptr);
  RendererOptions options;
  options.egl_platform = "device";
  options.device_index = 999;
  try {
    Renderer::Create(options);
    FAIL() << "expected runtime_error";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("Tried:"));
    EXPECT_THAT(e.what(), HasSubstr("DIFFTOP_EGL_PLATFORM"));
    EXPECT_THAT(e.what(), HasSubstr("libegl-mesa0"));
  }
}

}  // namespace
}  // namespace difftop
