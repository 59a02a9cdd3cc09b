#include "tasks/push_t_geometry.h"

#include <algorithm>
#include <boost/geometry.hpp>
#include <cmath>
#include <limits>

#include "tasks/common.h"

namespace difftop::planar {
namespace {

namespace bg = boost::geometry;
using BgPoint = bg::model::d2::point_xy<double>;
using BgPolygon = bg::model::polygon<BgPoint, /*ClockWise=*/false, /*Closed=*/true>;
using BgMulti = bg::model::multi_polygon<BgPolygon>;
using BgLinestring = bg::model::linestring<BgPoint>;
using BgSegment = bg::model::segment<BgPoint>;

BgPoint ToBoost(const Vec2& v) { return BgPoint(v.x(), v.y()); }

// The closed ring as a Boost polygon, as given (no reorientation).
BgPolygon ToBoostAsGiven(const Ring& ring) {
  BgPolygon p;
  for (const Vec2& v : ring) bg::append(p.outer(), ToBoost(v));
  bg::append(p.outer(), ToBoost(ring[0]));
  return p;
}

// The closed ring as a Boost polygon, turned counter-clockwise when it is not.
BgPolygon ToBoost(const Ring& ring) {
  BgPolygon p = ToBoostAsGiven(ring);
  bg::correct(p);
  return p;
}

// The ring's boundary without edge `skip`: the open polyline from vertex skip + 1 round to vertex skip.
BgLinestring BoundaryWithoutEdge(const Ring& ring, int skip) {
  const int n = static_cast<int>(ring.size());
  BgLinestring line;
  for (int k = 1; k <= n; ++k) bg::append(line, ToBoost(ring[(skip + k) % n]));
  return line;
}

}  // namespace

double Cross(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }

Vec2 Pose2::Rotate(const Vec2& v_B) const {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {c * v_B.x() - s * v_B.y(), s * v_B.x() + c * v_B.y()};
}

Vec2 Pose2::Unrotate(const Vec2& v_W) const {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {c * v_W.x() + s * v_W.y(), -s * v_W.x() + c * v_W.y()};
}

Pose2 PlanarOf(const Eigen::Isometry3d& X) { return Pose2{X.translation().head<2>(), YawOf(X)}; }

Ring Transform(const Ring& ring, const Pose2& X) {
  Ring out;
  out.reserve(ring.size());
  for (const Vec2& v : ring) out.push_back(X.ToWorld(v));
  return out;
}

Ring Rectangle(double size_x, double size_y, const Pose2& X) {
  const double hx = 0.5 * size_x, hy = 0.5 * size_y;
  return Transform({{-hx, -hy}, {hx, -hy}, {hx, hy}, {-hx, hy}}, X);
}

std::vector<UnionPiece> Union(const std::vector<Ring>& polygons) {
  BgMulti acc;
  for (const Ring& ring : polygons) {
    BgMulti next;
    bg::union_(acc, ToBoost(ring), next);
    acc = std::move(next);
  }
  std::vector<UnionPiece> pieces;
  for (const BgPolygon& piece : acc) {
    UnionPiece out;
    for (const BgPoint& q : piece.outer()) out.outer.emplace_back(q.x(), q.y());
    out.outer.pop_back();  // the closing point
    if (SignedArea(out.outer) < 0.0) std::reverse(out.outer.begin(), out.outer.end());
    out.holes = static_cast<int>(piece.inners().size());
    pieces.push_back(std::move(out));
  }
  return pieces;
}

Ring WithoutCollinearVertices(const Ring& ring) {
  Ring clean;
  const std::size_t n = ring.size();
  for (std::size_t i = 0; i < n; ++i) {
    const Vec2& prev = ring[(i + n - 1) % n];
    const Vec2& next = ring[(i + 1) % n];
    const Vec2 a = ring[i] - prev, b = next - ring[i];
    if (std::abs(Cross(a, b)) > 1e-12 * a.norm() * b.norm() || a.dot(b) < 0.0) clean.push_back(ring[i]);
  }
  return clean;
}

double Area(const Ring& ring) { return bg::area(ToBoost(ring)); }

double SignedArea(const Ring& ring) { return bg::area(ToBoostAsGiven(ring)); }

Vec2 Centroid(const Ring& ring) {
  BgPoint c;
  bg::centroid(ToBoost(ring), c);
  return {c.x(), c.y()};
}

double PolarMoment(const Ring& ring) {
  // Green's theorem over the edges (Boost.Geometry has no moments of area).
  double J = 0.0;
  const int n = static_cast<int>(ring.size());
  for (int i = 0; i < n; ++i) {
    const Vec2& a = ring[i];
    const Vec2& b = ring[(i + 1) % n];
    J += Cross(a, b) * (a.squaredNorm() + a.dot(b) + b.squaredNorm()) / 12.0;
  }
  return J;
}

double OverlapArea(const Ring& a, const Ring& b) {
  BgMulti out;
  bg::intersection(ToBoost(a), ToBoost(b), out);
  return bg::area(out);
}

Vec2 OutwardNormal(const Vec2& a, const Vec2& b) {
  const Vec2 t = (b - a).normalized();
  return {t.y(), -t.x()};
}

bool IsConvexVertex(const Ring& ring, int i) {
  const int n = static_cast<int>(ring.size());
  const Vec2& prev = ring[(i + n - 1) % n];
  const Vec2& v = ring[i];
  const Vec2& next = ring[(i + 1) % n];
  return Cross(v - prev, next - v) > 0.0;
}

Ring OffsetConvexCorners(const Ring& ring, double offset) {
  Ring out;
  const int n = static_cast<int>(ring.size());
  for (int i = 0; i < n; ++i) {
    if (!IsConvexVertex(ring, i)) continue;
    const Vec2& v = ring[i];
    const Vec2 n1 = OutwardNormal(ring[(i + n - 1) % n], v), n2 = OutwardNormal(v, ring[(i + 1) % n]);
    out.push_back(v + offset * (n1 + n2) / (1.0 + n1.dot(n2)));
  }
  return out;
}

Vec2 NearestPointOnSegment(const Vec2& q, const Vec2& a, const Vec2& b) {
  // Boost.Geometry 1.74 has no closest_points (1.80 on).
  const Vec2 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp((q - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return a + t * ab;
}

double PointSegmentDistance(const Vec2& q, const Vec2& a, const Vec2& b) {
  return bg::distance(ToBoost(q), BgSegment(ToBoost(a), ToBoost(b)));
}

Vec2 NearestBoundaryPoint(const Ring& ring, const Vec2& q) {
  Vec2 nearest = q;
  double best = std::numeric_limits<double>::infinity();
  const int n = static_cast<int>(ring.size());
  for (int i = 0; i < n; ++i) {
    const Vec2 c = NearestPointOnSegment(q, ring[i], ring[(i + 1) % n]);
    if ((c - q).norm() < best) {
      best = (c - q).norm();
      nearest = c;
    }
  }
  return nearest;
}

bool Inside(const Ring& ring, const Vec2& q) { return bg::within(ToBoost(q), ToBoost(ring)); }

double DistanceToPolygon(const Ring& ring, const Vec2& q) { return bg::distance(ToBoost(q), ToBoost(ring)); }

double DistanceToPolygonExceptEdge(const Ring& ring, const Vec2& q, int skip) {
  const BgPoint p = ToBoost(q);
  if (bg::covered_by(p, ToBoost(ring))) return 0.0;
  return bg::distance(p, BoundaryWithoutEdge(ring, skip));
}

double SegmentDistanceToPolygon(const Ring& ring, const Vec2& a, const Vec2& b) {
  return bg::distance(BgSegment(ToBoost(a), ToBoost(b)), ToBoost(ring));
}

}  // namespace difftop::planar
