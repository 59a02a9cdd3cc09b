#include "perception/analytic_scene.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace difftop {
namespace {

using ::testing::HasSubstr;

TEST(RenderAnalyticScene, DepthColourAndIdsOfABoxOnTheTable) {
  AnalyticScene scene;
  scene.table_half_size_m = 0.2;
  AnalyticBox box;
  box.X_WO.translation() = Eigen::Vector3d(0.0, 0.0, 0.05);
  box.half_extents_m = {0.05, 0.05, 0.05};
  box.rgb = {10, 20, 30};
  box.id = 4;
  scene.boxes.push_back(box);
  // Straight down from 1 m, 0.6 m wide at the table: the centre sees the box top, the border the floor
  // beyond the table (nothing).
  const Intrinsics k = Intrinsics::FromFov(33, 33, 2.0 * std::atan(0.3) * 180.0 / M_PI);
  const CameraImage image = RenderAnalyticScene(scene, "top", k, LookAt({0, 0, 1}, {0, 0, 0}, {0, 1, 0}));
  ASSERT_EQ(image.depth_m.size(), 33u * 33u);
  const int centre = 16 * 33 + 16;
  EXPECT_FLOAT_EQ(image.depth_m[centre], 0.9f);
  EXPECT_EQ(image.segmentation[centre], 4);
  EXPECT_EQ(image.rgb[3 * centre + 2], 30);
  const int on_table = 16 * 33 + 8;  // ray through x_W = -0.145 m: outside the box, on the table
  EXPECT_FLOAT_EQ(image.depth_m[on_table], 1.0f);
  EXPECT_EQ(image.segmentation[on_table], scene.table_id);
  EXPECT_EQ(image.rgb[3 * on_table], 128);
  EXPECT_EQ(image.depth_m[0], std::numeric_limits<float>::infinity());
  EXPECT_EQ(image.segmentation[0], -1);
  EXPECT_EQ(image.rgb[0], 0);
}

}  // namespace
}  // namespace difftop
