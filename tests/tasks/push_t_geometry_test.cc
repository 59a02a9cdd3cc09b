// push_t_geometry: poses, the footprint union, distances, inside tests and areas against hand-computed
// cases (a square, two shifted squares, a T of known dimensions).
#include "tasks/push_t_geometry.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace difftop::planar {
namespace {

constexpr double kTol = 1e-12;

// The square [-1, 1]^2, counter-clockwise from (-1, -1); edge i runs from vertex i to i + 1, so edge 1
// is the side x = 1.
Ring Square() { return {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}}; }

// A T: the bar [-0.1, 0.1] x [0.15, 0.2] on top of the stem [-0.025, 0.025] x [0, 0.15].
Ring T() {
  const std::vector<UnionPiece> pieces = Union(
      {Rectangle(0.2, 0.05, Pose2{Vec2(0, 0.175), 0.0}), Rectangle(0.05, 0.15, Pose2{Vec2(0, 0.075), 0.0})});
  EXPECT_EQ(pieces.size(), 1u);
  return WithoutCollinearVertices(pieces.at(0).outer);
}

void ExpectNear(const Vec2& actual, const Vec2& expected, double tol = kTol) {
  EXPECT_NEAR(actual.x(), expected.x(), tol);
  EXPECT_NEAR(actual.y(), expected.y(), tol);
}

TEST(PlanarGeometry, CrossIsPositiveCounterClockwise) {
  EXPECT_EQ(Cross({1, 0}, {0, 1}), 1.0);
  EXPECT_EQ(Cross({0, 1}, {1, 0}), -1.0);
  EXPECT_EQ(Cross({2, 2}, {1, 1}), 0.0);
}

TEST(PlanarGeometry, Pose2MapsBodyPointsToTheWorldAndBack) {
  const Pose2 X{Vec2(1, 2), M_PI / 2};  // a quarter turn: B's x axis is W's y axis
  ExpectNear(X.Rotate({1, 0}), {0, 1});
  ExpectNear(X.ToWorld({1, 0}), {1, 3});
  ExpectNear(X.ToWorld({0, 1}), {0, 2});
  ExpectNear(X.ToBody({1, 3}), {1, 0});
  ExpectNear(X.Unrotate(X.Rotate({0.3, -0.7})), {0.3, -0.7});
  const Ring moved = Transform(Square(), X);
  ASSERT_EQ(moved.size(), 4u);
  ExpectNear(moved[0], {2, 1});  // (-1, -1) turned to (1, -1), then shifted by (1, 2)
  const Eigen::Isometry3d X3 =
      Eigen::Translation3d(1, 2, 0.5) * Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ());
  const Pose2 planar = PlanarOf(X3);
  ExpectNear(planar.p, {1, 2});
  EXPECT_NEAR(planar.yaw, 0.3, kTol);
}

TEST(PlanarGeometry, RectangleIsCounterClockwiseFromTheLowerLeftCorner) {
  const Ring r = Rectangle(2.0, 1.0, Pose2{Vec2(0, 0), 0.0});
  ASSERT_EQ(r.size(), 4u);
  ExpectNear(r[0], {-1, -0.5});
  ExpectNear(r[1], {1, -0.5});
  ExpectNear(r[2], {1, 0.5});
  ExpectNear(r[3], {-1, 0.5});
  EXPECT_NEAR(SignedArea(r), 2.0, kTol);
  Ring clockwise = r;
  std::reverse(clockwise.begin(), clockwise.end());
  EXPECT_NEAR(SignedArea(clockwise), -2.0, kTol);
  EXPECT_NEAR(Area(clockwise), 2.0, kTol);
}

TEST(PlanarGeometry, UnionOfTheTIsOneEightCornerPieceOfBothAreas) {
  const Ring t = T();
  EXPECT_EQ(t.size(), 8u);
  EXPECT_GT(SignedArea(t), 0.0);
  EXPECT_NEAR(Area(t), 0.2 * 0.05 + 0.05 * 0.15, kTol);
  // Centroid: the parts' centroids weighted by their areas (0.01 at y 0.175, 0.0075 at y 0.075).
  ExpectNear(Centroid(t), {0.0, (0.01 * 0.175 + 0.0075 * 0.075) / 0.0175});
  int convex = 0;
  for (int i = 0; i < 8; ++i) convex += IsConvexVertex(t, i) ? 1 : 0;
  EXPECT_EQ(convex, 6);  // all but the two corners under the bar
}

TEST(PlanarGeometry, UnionReportsPiecesAndHoles) {
  const Pose2 origin;
  EXPECT_EQ(Union({Rectangle(1, 1, origin), Rectangle(1, 1, Pose2{Vec2(3, 0), 0.0})}).size(), 2u);
  // Four walls around a 1 x 1 hole.
  const std::vector<UnionPiece> frame =
      Union({Rectangle(3, 1, Pose2{Vec2(0, 1), 0.0}), Rectangle(3, 1, Pose2{Vec2(0, -1), 0.0}),
             Rectangle(1, 3, Pose2{Vec2(1, 0), 0.0}), Rectangle(1, 3, Pose2{Vec2(-1, 0), 0.0})});
  ASSERT_EQ(frame.size(), 1u);
  EXPECT_EQ(frame[0].holes, 1);
  EXPECT_NEAR(Area(frame[0].outer), 9.0, kTol);  // the outer ring only
}

TEST(PlanarGeometry, WithoutCollinearVerticesDropsPointsOnStraightEdges) {
  const Ring with_midpoints = {{-1, -1}, {0, -1}, {1, -1}, {1, 0}, {1, 1}, {-1, 1}, {-1, 0}};
  const Ring clean = WithoutCollinearVertices(with_midpoints);
  ASSERT_EQ(clean.size(), 4u);
  ExpectNear(clean[0], {-1, -1});
  ExpectNear(clean[1], {1, -1});
  ExpectNear(clean[2], {1, 1});
  ExpectNear(clean[3], {-1, 1});
}

TEST(PlanarGeometry, PolarMomentOfRectangles) {
  // Square of side 2 about its centre: 2 * (integral of x^2 over [-1, 1]) * 2 = 8 / 3.
  EXPECT_NEAR(PolarMoment(Square()), 8.0 / 3.0, kTol);
  // An a x b rectangle: a b (a^2 + b^2) / 12.
  EXPECT_NEAR(PolarMoment(Rectangle(0.2, 0.05, Pose2())), 0.2 * 0.05 * (0.04 + 0.0025) / 12.0, kTol);
  // Moved away from the origin by d: plus area * d^2 (parallel axes).
  EXPECT_NEAR(PolarMoment(Rectangle(2, 2, Pose2{Vec2(3, 4), 0.0})), 8.0 / 3.0 + 4.0 * 25.0, 1e-10);
}

TEST(PlanarGeometry, OverlapOfShiftedSquares) {
  const Ring a = Rectangle(1, 1, Pose2());
  EXPECT_NEAR(OverlapArea(a, a), 1.0, kTol);
  EXPECT_NEAR(OverlapArea(a, Rectangle(1, 1, Pose2{Vec2(0.5, 0.25), 0.0})), 0.5 * 0.75, kTol);
  EXPECT_NEAR(OverlapArea(a, Rectangle(1, 1, Pose2{Vec2(-0.2, 0.9), 0.0})), 0.8 * 0.1, kTol);
  EXPECT_EQ(OverlapArea(a, Rectangle(1, 1, Pose2{Vec2(1.0, 0.0), 0.0})), 0.0);  // sharing an edge
  EXPECT_EQ(OverlapArea(a, Rectangle(1, 1, Pose2{Vec2(3.0, 0.0), 0.0})), 0.0);
  // Turned by 45 degrees about the same centre: the square minus four corner triangles of legs
  // 1 - 1 / sqrt(2) (an octagon).
  const double leg = 1.0 - std::sqrt(0.5);
  EXPECT_NEAR(OverlapArea(a, Rectangle(1, 1, Pose2{Vec2(0, 0), M_PI / 4})), 1.0 - 2.0 * leg * leg, 1e-12);
}

TEST(PlanarGeometry, OutwardNormalsOfACounterClockwiseRing) {
  ExpectNear(OutwardNormal({-1, -1}, {1, -1}), {0, -1});  // the bottom edge
  ExpectNear(OutwardNormal({1, -1}, {1, 1}), {1, 0});     // the right edge
  ExpectNear(OutwardNormal({0, 0}, {3, 3}), {std::sqrt(0.5), -std::sqrt(0.5)});
}

TEST(PlanarGeometry, OffsetConvexCornersSitOnTheBisectors) {
  const Ring corners = OffsetConvexCorners(Square(), 0.5);
  ASSERT_EQ(corners.size(), 4u);
  ExpectNear(corners[0], {-1.5, -1.5});
  ExpectNear(corners[2], {1.5, 1.5});
  // On the T, only the six convex corners get a node, each 0.01 from both its edges' lines, so sqrt(2) *
  // 0.01 from the T.
  const Ring t = T();
  const Ring nodes = OffsetConvexCorners(t, 0.01);
  ASSERT_EQ(nodes.size(), 6u);
  for (const Vec2& q : nodes) EXPECT_NEAR(DistanceToPolygon(t, q), std::sqrt(2.0) * 0.01, 1e-12);
}

TEST(PlanarGeometry, PointToSegment) {
  const Vec2 a(0, 0), b(2, 0);
  EXPECT_NEAR(PointSegmentDistance({1, 1}, a, b), 1.0, kTol);
  ExpectNear(NearestPointOnSegment({1, 1}, a, b), {1, 0});
  EXPECT_NEAR(PointSegmentDistance({3, 1}, a, b), std::sqrt(2.0), kTol);  // beyond b
  ExpectNear(NearestPointOnSegment({3, 1}, a, b), {2, 0});
  EXPECT_NEAR(PointSegmentDistance({-1, 0}, a, b), 1.0, kTol);  // before a, on the line
  EXPECT_EQ(PointSegmentDistance({0.5, 0}, a, b), 0.0);
  EXPECT_NEAR(PointSegmentDistance({1, 1}, a, a), std::sqrt(2.0), kTol);  // a degenerate segment
  ExpectNear(NearestPointOnSegment({1, 1}, a, a), a);
}

TEST(PlanarGeometry, InsideIsStrict) {
  const Ring s = Square();
  EXPECT_TRUE(Inside(s, {0, 0}));
  EXPECT_TRUE(Inside(s, {0.99, -0.99}));
  EXPECT_FALSE(Inside(s, {1, 0}));  // on the boundary
  EXPECT_FALSE(Inside(s, {1, 1}));  // a vertex
  EXPECT_FALSE(Inside(s, {1.5, 0}));
  const Ring t = T();
  EXPECT_TRUE(Inside(t, {0.0, 0.1}));     // in the stem
  EXPECT_TRUE(Inside(t, {-0.09, 0.19}));  // in the bar's left end
  EXPECT_FALSE(Inside(t, {0.06, 0.1}));   // beside the stem, under the bar
  EXPECT_FALSE(Inside(t, {0.0, 0.21}));   // above the bar
}

TEST(PlanarGeometry, DistanceToASquare) {
  const Ring s = Square();
  EXPECT_NEAR(DistanceToPolygon(s, {3, 0}), 2.0, kTol);
  EXPECT_NEAR(DistanceToPolygon(s, {2, 2}), std::sqrt(2.0), kTol);  // to the corner
  EXPECT_NEAR(DistanceToPolygon(s, {0.5, -1.25}), 0.25, kTol);
  EXPECT_EQ(DistanceToPolygon(s, {0.5, 0.5}), 0.0);  // inside
  EXPECT_EQ(DistanceToPolygon(s, {1, 0}), 0.0);      // on the boundary
  // Clockwise input is the same polygon.
  Ring clockwise = s;
  std::reverse(clockwise.begin(), clockwise.end());
  EXPECT_NEAR(DistanceToPolygon(clockwise, {3, 0}), 2.0, kTol);
}

TEST(PlanarGeometry, DistanceToTheT) {
  const Ring t = T();
  // Beside the stem under the bar: the stem's side (0.035) is nearer than the bar's underside (0.05)...
  EXPECT_NEAR(DistanceToPolygon(t, {0.06, 0.1}), 0.035, kTol);
  // ... until close under the bar.
  EXPECT_NEAR(DistanceToPolygon(t, {0.06, 0.14}), 0.01, kTol);
  // Off the bar's corner.
  EXPECT_NEAR(DistanceToPolygon(t, {0.13, 0.24}), 0.05, kTol);
  EXPECT_EQ(DistanceToPolygon(t, {0.0, 0.17}), 0.0);
}

TEST(PlanarGeometry, DistanceExceptOneEdge) {
  const Ring s = Square();
  // Right of the side x = 1 (edge 1): 0.5 to it, sqrt(0.25 + 1) to the nearest corner of the others.
  EXPECT_NEAR(DistanceToPolygon(s, {1.5, 0}), 0.5, kTol);
  EXPECT_NEAR(DistanceToPolygonExceptEdge(s, {1.5, 0}, 1), std::sqrt(1.25), kTol);
  EXPECT_NEAR(DistanceToPolygonExceptEdge(s, {1.5, 0}, 3), 0.5, kTol);  // the far side left out
  EXPECT_NEAR(DistanceToPolygonExceptEdge(s, {0, -3}, 0), std::sqrt(5.0), kTol);
  EXPECT_EQ(DistanceToPolygonExceptEdge(s, {0.5, 0}, 1), 0.0);  // inside
}

TEST(PlanarGeometry, SegmentToPolygon) {
  const Ring s = Square();
  EXPECT_NEAR(SegmentDistanceToPolygon(s, {2, -3}, {2, 3}), 1.0, kTol);            // parallel to a side
  EXPECT_NEAR(SegmentDistanceToPolygon(s, {3, 0}, {0, 3}), std::sqrt(0.5), kTol);  // past the corner (1, 1)
  EXPECT_NEAR(SegmentDistanceToPolygon(s, {3, 3}, {4, 2}), std::sqrt(8.0), kTol);  // endpoint to corner
  EXPECT_EQ(SegmentDistanceToPolygon(s, {-2, 0}, {2, 0}), 0.0);                    // crossing
  EXPECT_EQ(SegmentDistanceToPolygon(s, {-0.5, 0}, {0.5, 0}), 0.0);                // inside
  EXPECT_EQ(SegmentDistanceToPolygon(s, {0.5, 0}, {3, 0}), 0.0);                   // leaving
  EXPECT_EQ(SegmentDistanceToPolygon(s, {2, 0}, {0, 2}), 0.0);                     // touching the corner
  // Across the notch under the T's bar, beside the stem: the segment passes 0.01 under the bar.
  EXPECT_NEAR(SegmentDistanceToPolygon(T(), {0.04, 0.14}, {0.2, 0.14}), 0.01, kTol);
}

TEST(PlanarGeometry, NearestBoundaryPoint) {
  const Ring s = Square();
  ExpectNear(NearestBoundaryPoint(s, {3, 0.5}), {1, 0.5});
  ExpectNear(NearestBoundaryPoint(s, {0.2, 0.9}), {0.2, 1});  // from inside
  ExpectNear(NearestBoundaryPoint(s, {2, -2}), {1, -1});
}

}  // namespace
}  // namespace difftop::planar
