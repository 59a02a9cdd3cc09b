#pragma once
/// The planar geometry of push_t and its expert: poses in the table plane, the block's footprint as a
/// polygon, and the distances, inside tests and areas between points, segments and polygons.
///
/// Conventions: points are Eigen::Vector2d in metres, in the frame the caller names (B: the block, origin
/// at the footprint's centroid; W: the world). A Ring is a simple polygon given by its vertices in order,
/// not closed (the first vertex is not repeated at the end); functions that need an orientation say so.
/// The implementation is Boost.Geometry (distances, inside tests, union, intersection, areas, centroid)
/// built with BOOST_GEOMETRY_NO_ROBUSTNESS, so overlay operations are exact up to floating-point
/// rounding. Hand-written where Boost 1.74 has no such algorithm: nearest points (closest_points came in
/// 1.80), the polar moment of area, the removal of collinear vertices and the offset corners.

#include <Eigen/Geometry>
#include <vector>

namespace difftop::planar {

using Vec2 = Eigen::Vector2d;
using Ring = std::vector<Vec2>;

/// z component of the cross product (a, 0) x (b, 0): > 0 when b is counter-clockwise from a.
double Cross(const Vec2& a, const Vec2& b);

/// A planar pose X_WB (position of B's origin in W and B's yaw about z): maps points of frame B to W.
struct Pose2 {
  Vec2 p = Vec2::Zero();
  double yaw = 0.0;
  /// A vector of B expressed in W (rotation only).
  Vec2 Rotate(const Vec2& v_B) const;
  /// A vector of W expressed in B (rotation only).
  Vec2 Unrotate(const Vec2& v_W) const;
  /// A point of B in W: p + R(yaw) q_B.
  Vec2 ToWorld(const Vec2& q_B) const { return p + Rotate(q_B); }
  /// A point of W in B: R(yaw)^T (q_W - p).
  Vec2 ToBody(const Vec2& q_W) const { return Unrotate(q_W - p); }
};

/// The planar part of a 3D pose: its x, y and the yaw of its x axis about world z.
Pose2 PlanarOf(const Eigen::Isometry3d& X);

/// The ring's vertices mapped by X (from X's body frame to its parent frame), in the same order.
Ring Transform(const Ring& ring, const Pose2& X);

/// The rectangle of extents size_x by size_y centred on X's origin, along X's axes, in X's parent frame:
/// counter-clockwise, starting at the corner (-x, -y).
Ring Rectangle(double size_x, double size_y, const Pose2& X);

/// One connected piece of a union: its outer ring (counter-clockwise) and how many holes it has.
struct UnionPiece {
  Ring outer;
  int holes = 0;
};

/// The union of the polygons (each a ring of either orientation) as its connected pieces. The outer rings
/// are counter-clockwise and may keep collinear vertices where the inputs' edges met.
std::vector<UnionPiece> Union(const std::vector<Ring>& polygons);

/// The ring without the vertices where it goes straight on (collinear with both neighbours, relative
/// tolerance 1e-12); vertices where it turns back (spikes) are kept.
Ring WithoutCollinearVertices(const Ring& ring);

/// Unsigned area of the polygon, m^2.
double Area(const Ring& ring);

/// Signed area: > 0 when the ring is counter-clockwise.
double SignedArea(const Ring& ring);

/// The polygon's centroid (the centre of its area), in the ring's frame.
Vec2 Centroid(const Ring& ring);

/// Polar second moment of the polygon's area about the frame's origin, integral of |q|^2 dA (m^4);
/// the ring must be counter-clockwise. sqrt(PolarMoment / Area) is the radius of gyration about the
/// origin.
double PolarMoment(const Ring& ring);

/// Area of the intersection of two polygons (m^2; 0 when they are disjoint or only touch).
double OverlapArea(const Ring& a, const Ring& b);

/// The unit outward normal of edge a -> b of a counter-clockwise ring (the edge's direction turned
/// clockwise by a quarter turn). a != b.
Vec2 OutwardNormal(const Vec2& a, const Vec2& b);

/// True when vertex i of a counter-clockwise ring is convex (the ring turns left there).
bool IsConvexVertex(const Ring& ring, int i);

/// For each convex vertex of a counter-clockwise ring, in ring order: the point outside it at distance
/// `offset` from both its edges' lines (on the vertex's bisector).
Ring OffsetConvexCorners(const Ring& ring, double offset);

/// The point of segment ab closest to q (a when a == b).
Vec2 NearestPointOnSegment(const Vec2& q, const Vec2& a, const Vec2& b);

/// Distance from q to segment ab.
double PointSegmentDistance(const Vec2& q, const Vec2& a, const Vec2& b);

/// The point of the ring's boundary (its edges) closest to q; the first edge's point on ties.
Vec2 NearestBoundaryPoint(const Ring& ring, const Vec2& q);

/// True when q lies strictly inside the polygon (false on its boundary).
bool Inside(const Ring& ring, const Vec2& q);

/// Distance from q to the polygon as an area: 0 when q is inside or on the boundary, else the distance
/// to the nearest edge.
double DistanceToPolygon(const Ring& ring, const Vec2& q);

/// Like DistanceToPolygon, but measured to every edge except edge `skip` (from vertex skip to skip + 1):
/// 0 when q is inside or on the boundary, else the distance to the nearest other edge.
double DistanceToPolygonExceptEdge(const Ring& ring, const Vec2& q, int skip);

/// Distance between segment ab and the polygon as an area: 0 when the segment touches, crosses or lies
/// inside it, else the shortest distance between the segment and the edges.
double SegmentDistanceToPolygon(const Ring& ring, const Vec2& a, const Vec2& b);

}  // namespace difftop::planar
