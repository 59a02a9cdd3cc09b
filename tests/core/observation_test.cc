#include "core/observation.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace difftop {
namespace {

using ::testing::HasSubstr;

TEST(LookAt, BuildsOpenCvCameraAxes) {
  // Looking along +x from the origin with z up: x_C (right) = -y_W, y_C (down) = -z_W, z_C = +x_W.
  const Eigen::Isometry3d X_WC = LookAt({0, 0, 0}, {2, 0, 0});
  EXPECT_LT((X_WC.linear().col(0) - Eigen::Vector3d(0, -1, 0)).norm(), 1e-12);
  EXPECT_LT((X_WC.linear().col(1) - Eigen::Vector3d(0, 0, -1)).norm(), 1e-12);
  EXPECT_LT((X_WC.linear().col(2) - Eigen::Vector3d(1, 0, 0)).norm(), 1e-12);
  EXPECT_NEAR(X_WC.linear().determinant(), 1.0, 1e-12);
  try {
    LookAt({0, 0, 1}, {0, 0, 0});
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("parallel to up_W"));
  }
  EXPECT_THROW(LookAt({1, 2, 3}, {1, 2, 3}), std::invalid_argument);
}

TEST(Intrinsics, FromFovCentresThePrincipalPoint) {
  const Intrinsics k = Intrinsics::FromFov(84, 64, 90.0);
  EXPECT_DOUBLE_EQ(k.cx, 42.0);
  EXPECT_DOUBLE_EQ(k.cy, 32.0);
  EXPECT_NEAR(k.fy, 32.0, 1e-12);  // tan(45 deg) = 1
  EXPECT_DOUBLE_EQ(k.fx, k.fy);
}

}  // namespace
}  // namespace difftop
