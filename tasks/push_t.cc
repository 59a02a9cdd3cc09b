#include "tasks/push_t.h"

#include <algorithm>
#include <array>
#include <boost/geometry.hpp>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "core/errors.h"
#include "tasks/common.h"

namespace difftop {
namespace {

namespace bg = boost::geometry;
using BgPoint = bg::model::d2::point_xy<double>;
using BgPolygon = bg::model::polygon<BgPoint, /*ClockWise=*/false, /*Closed=*/true>;
using BgMulti = bg::model::multi_polygon<BgPolygon>;
using Vec2 = Eigen::Vector2d;

double Cross(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }

BgPolygon ToBoost(const std::vector<Vec2>& ring) {
  BgPolygon p;
  for (const Vec2& v : ring) bg::append(p.outer(), BgPoint(v.x(), v.y()));
  bg::append(p.outer(), BgPoint(ring[0].x(), ring[0].y()));
  bg::correct(p);
  return p;
}

/// A planar pose: position and yaw; maps points between the body frame B and the world W.
struct Pose2 {
  Vec2 p = Vec2::Zero();
  double yaw = 0.0;
  Vec2 Rotate(const Vec2& v_B) const {
    const double c = std::cos(yaw), s = std::sin(yaw);
    return {c * v_B.x() - s * v_B.y(), s * v_B.x() + c * v_B.y()};
  }
  Vec2 Unrotate(const Vec2& v_W) const {
    const double c = std::cos(yaw), s = std::sin(yaw);
    return {c * v_W.x() + s * v_W.y(), -s * v_W.x() + c * v_W.y()};
  }
  Vec2 ToWorld(const Vec2& q_B) const { return p + Rotate(q_B); }
  Vec2 ToBody(const Vec2& q_W) const { return Unrotate(q_W - p); }
};

Pose2 PlanarOf(const Eigen::Isometry3d& X) { return Pose2{X.translation().head<2>(), YawOf(X)}; }

std::vector<Vec2> Transform(const std::vector<Vec2>& ring, const Pose2& X) {
  std::vector<Vec2> out;
  out.reserve(ring.size());
  for (const Vec2& v : ring) out.push_back(X.ToWorld(v));
  return out;
}

double PointSegmentDistance(const Vec2& q, const Vec2& a, const Vec2& b) {
  const Vec2 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp((q - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + t * ab - q).norm();
}

bool SegmentsCross(const Vec2& a, const Vec2& b, const Vec2& c, const Vec2& d) {
  const double d1 = Cross(b - a, c - a), d2 = Cross(b - a, d - a);
  const double d3 = Cross(d - c, a - c), d4 = Cross(d - c, b - c);
  return ((d1 > 0) != (d2 > 0)) && ((d3 > 0) != (d4 > 0)) && d1 != 0 && d2 != 0 && d3 != 0 && d4 != 0;
}

/// Crossing-number point-in-polygon test.
bool Inside(const std::vector<Vec2>& poly, const Vec2& q) {
  bool in = false;
  for (std::size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    const Vec2& a = poly[i];
    const Vec2& b = poly[j];
    if ((a.y() > q.y()) != (b.y() > q.y()) &&
        q.x() < (b.x() - a.x()) * (q.y() - a.y()) / (b.y() - a.y()) + a.x()) {
      in = !in;
    }
  }
  return in;
}

/// Distance from q to the polygon's boundary edges, leaving out edge `skip` (0 when q is inside).
double DistanceToPolygon(const std::vector<Vec2>& poly, const Vec2& q, int skip = -1) {
  if (Inside(poly, q)) return 0.0;
  double d = std::numeric_limits<double>::infinity();
  const int n = static_cast<int>(poly.size());
  for (int i = 0; i < n; ++i) {
    if (i != skip) d = std::min(d, PointSegmentDistance(q, poly[i], poly[(i + 1) % n]));
  }
  return d;
}

/// Distance between segment ab and the polygon (0 when they intersect or ab is inside).
double SegmentDistanceToPolygon(const std::vector<Vec2>& poly, const Vec2& a, const Vec2& b) {
  if (Inside(poly, a) || Inside(poly, b)) return 0.0;
  double d = std::numeric_limits<double>::infinity();
  const int n = static_cast<int>(poly.size());
  for (int i = 0; i < n; ++i) {
    const Vec2& c = poly[i];
    const Vec2& e = poly[(i + 1) % n];
    if (SegmentsCross(a, b, c, e)) return 0.0;
    d = std::min(
        {d, PointSegmentDistance(a, c, e), PointSegmentDistance(b, c, e), PointSegmentDistance(c, a, b)});
  }
  return d;
}

/// The box parts of a block-like object's geometry (a box, or a compound of boxes), validated.
std::vector<ShapePart> BoxParts(const ObjectConfig& o) {
  std::vector<ShapePart> parts;
  if (o.geometry.shape == "box") {
    ShapePart p;
    p.size_m = o.geometry.size_m;
    parts.push_back(p);
  } else if (o.geometry.shape == "compound") {
    parts = o.geometry.parts;
  } else {
    throw ConfigError(o.geometry.where, "push_t: object '" + o.name +
                                            "' must be a box or a compound of boxes, found shape '" +
                                            o.geometry.shape + "'");
  }
  for (std::size_t i = 0; i < parts.size(); ++i) {
    const ShapePart& p = parts[i];
    if (p.shape != "box" || std::abs(p.rpy_rad[0]) > 1e-9 || std::abs(p.rpy_rad[1]) > 1e-9) {
      throw ConfigError(o.geometry.where, "push_t: part " + std::to_string(i) + " of object '" + o.name +
                                              "' must be a box with zero roll and pitch (found shape '" +
                                              p.shape + "')");
    }
  }
  return parts;
}

/// The union of the parts' rectangles (projected on the plane z = 0 of the object frame): one
/// counter-clockwise ring without collinear vertices.
std::vector<Vec2> Footprint(const ObjectConfig& o, const std::vector<ShapePart>& parts) {
  BgMulti acc;
  for (const ShapePart& p : parts) {
    const double hx = 0.5 * p.size_m[0], hy = 0.5 * p.size_m[1];
    const Pose2 X{Vec2(p.position_m[0], p.position_m[1]), p.rpy_rad[2]};
    const BgPolygon rect = ToBoost(Transform({{-hx, -hy}, {hx, -hy}, {hx, hy}, {-hx, hy}}, X));
    BgMulti next;
    bg::union_(acc, rect, next);
    acc = std::move(next);
  }
  if (acc.size() != 1 || !acc[0].inners().empty()) {
    throw ConfigError(o.geometry.where, "push_t: the parts of object '" + o.name +
                                            "' must form one connected footprint without holes (found " +
                                            std::to_string(acc.size()) + " pieces)");
  }
  std::vector<Vec2> ring;
  for (const BgPoint& q : acc[0].outer()) ring.emplace_back(q.x(), q.y());
  ring.pop_back();  // the closing point
  double signed_area = 0.0;
  for (std::size_t i = 0; i < ring.size(); ++i) signed_area += Cross(ring[i], ring[(i + 1) % ring.size()]);
  if (signed_area < 0.0) std::reverse(ring.begin(), ring.end());
  std::vector<Vec2> clean;
  const std::size_t n = ring.size();
  for (std::size_t i = 0; i < n; ++i) {
    const Vec2& prev = ring[(i + n - 1) % n];
    const Vec2& next = ring[(i + 1) % n];
    const Vec2 a = ring[i] - prev, b = next - ring[i];
    if (std::abs(Cross(a, b)) > 1e-12 * a.norm() * b.norm() || a.dot(b) < 0.0) clean.push_back(ring[i]);
  }
  return clean;
}

double PolygonArea(const std::vector<Vec2>& ring) { return bg::area(ToBoost(ring)); }

double OverlapArea(const std::vector<Vec2>& a, const std::vector<Vec2>& b) {
  BgMulti out;
  bg::intersection(ToBoost(a), ToBoost(b), out);
  return bg::area(out);
}

// ---------------------------------------------------------------------------------------------------
// The expert.

constexpr double kTightClearanceM = 0.005;   // pusher surface to block along every path segment
constexpr double kCornerClearanceM = 0.015;  // graph nodes: offset of the pusher surface from convex corners
constexpr double kPreContactM = 0.006;  // the approach stops this far (surface to surface) from the contact
constexpr double kEdgeEndMarginM = 0.008;  // contacts keep this far from the ends of their edge
constexpr double kContactSpacingM = 0.01;  // spacing of candidate contacts along an edge
constexpr double kMaxPushM = 0.08;         // longest planned push before choosing again
constexpr int kMaxPushSteps = 30;
constexpr int kMaxApproachSteps = 80;  // then push from wherever the pusher got to
constexpr int kMaxRetreatSteps = 4;
constexpr double kWaypointToleranceM = 0.003;
constexpr double kMinPushStepM = 0.0015;  // pusher advance per control step while pushing
constexpr double kMaxPushStepM = 0.008;
constexpr double kStopPushM = 0.001;          // a push ends when its predicted useful length drops below this
constexpr double kRotationLever = 1.0 / 3.0;  // |tau| > kRotationLever * c: a rotation push (mode-restricted)
constexpr int kPathCandidates = 8;            // candidates (best predicted gain first) that get a path
constexpr double kOverheadSteps = 3.0;        // steps per push besides the path and the push itself
constexpr double kCoverageMargin = 0.02;      // stop at success.coverage + this (at most 0.995)

constexpr double kMaxTiltRad = 0.5;  // Failed(): the block's z axis this far from vertical

const std::array<const char*, 3> kModes = {"bar_left", "bar_right", "stem"};

class PushTExpert : public Expert {
 public:
  explicit PushTExpert(const PushT* task) : task_(task) {
    const TaskConfig& config = task->config();
    poly_ = task->footprint_B();
    const int n = static_cast<int>(poly_.size());
    pusher_radius_m_ = config.robot.pusher_radius_m;
    // Graph nodes off the convex corners.
    for (int i = 0; i < n; ++i) {
      const Vec2& prev = poly_[(i + n - 1) % n];
      const Vec2& v = poly_[i];
      const Vec2& next = poly_[(i + 1) % n];
      if (Cross(v - prev, next - v) <= 0.0) continue;  // concave
      const Vec2 n1 = OutwardNormal(prev, v), n2 = OutwardNormal(v, next);
      corner_nodes_B_.push_back(v + (pusher_radius_m_ + kCornerClearanceM) * (n1 + n2) / (1.0 + n1.dot(n2)));
    }
    // Limit-surface length c: the footprint's radius of gyration about its centroid.
    double J = 0.0;
    for (int i = 0; i < n; ++i) {
      const Vec2& a = poly_[i];
      const Vec2& b = poly_[(i + 1) % n];
      J += Cross(a, b) * (a.squaredNorm() + a.dot(b) + b.squaredNorm()) / 12.0;
    }
    c_m_ = std::sqrt(J / task->footprint_area_m2());
    // Coverage-equivalent length of one radian: coverage loss per radian / loss per metre.
    const Eigen::Isometry3d X_WT = task->X_WTarget();
    const double dt = 1e-3, dr = 1e-2;
    const double loss_x = 1.0 - task->Coverage(X_WT * PlanarPose(dt, 0, 0, 0));
    const double loss_y = 1.0 - task->Coverage(X_WT * PlanarPose(0, dt, 0, 0));
    const double loss_r = 1.0 - task->Coverage(X_WT * PlanarPose(0, 0, 0, dr));
    yaw_weight_m_ = (loss_r / dr) / (0.5 * (loss_x + loss_y) / dt);
    stop_coverage_ = std::min(0.995, task->success_param("coverage") + kCoverageMargin);
    resume_coverage_ = task->success_param("coverage") + 0.005;
    target_ = PlanarOf(X_WT);
    for (int i = 0; i < 3; ++i) {
      ws_min_[i] = config.robot.workspace_min_m[i];
      ws_max_[i] = config.robot.workspace_max_m[i];
    }
  }

  void Reset(Rng* rng) override {
    mode_ = static_cast<int>(rng->UniformInt(kModes.size()));
    phase_ = Phase::kPlan;
    finishing_ = false;
  }

  std::string mode() const override { return kModes[mode_]; }

  Eigen::VectorXf Act(const Scene& scene) override {
    const Robot& robot = scene.robot();
    const Eigen::Isometry3d X_WB3 = scene.X_WO("block");
    const Pose2 X = PlanarOf(X_WB3);
    const Vec2 p = robot.X_WG().translation().head<2>();
    const double coverage = task_->Coverage(X_WB3);
    if (!finishing_ && coverage >= stop_coverage_) {
      finishing_ = true;
      if (phase_ == Phase::kPush) {
        Next(Phase::kRetreat);
      } else if (phase_ != Phase::kRetreat) {
        Next(Phase::kHold);
      }
    }
    if (phase_ == Phase::kHold && coverage < resume_coverage_) {
      finishing_ = false;
      Next(Phase::kPlan);
    }
    ++phase_steps_;
    const Eigen::VectorXf stay = Eigen::VectorXf::Zero(robot.config().action_dim());
    // Phases hand over within one control step; every cycle through them moves the pusher, so a few
    // passes always suffice.
    for (int pass = 0; pass < 8; ++pass) {
      switch (phase_) {
        case Phase::kPlan:
          if (!Plan(X, p)) return stay;
          Next(Phase::kApproach);
          waypoint_ = 0;
          break;
        case Phase::kApproach:
          while (waypoint_ < path_B_.size() &&
                 (X.ToWorld(path_B_[waypoint_]) - p).norm() <= kWaypointToleranceM) {
            ++waypoint_;
          }
          if (waypoint_ < path_B_.size() && phase_steps_ <= kMaxApproachSteps) {
            return Move(robot, X.ToWorld(path_B_[waypoint_]));
          }
          Next(Phase::kPush);
          pushed_m_ = 0.0;
          break;
        case Phase::kPush: {
          const double u = UsefulPush(X, push_);
          if (u >= kStopPushM && pushed_m_ < kMaxPushM && phase_steps_ <= kMaxPushSteps) {
            const double s = std::clamp(u, kMinPushStepM, kMaxPushStepM);
            pushed_m_ += s;
            const Vec2 c_W = X.ToWorld(push_.c_B), n_W = X.Rotate(push_.n_B);
            return Move(robot, c_W - n_W * (pusher_radius_m_ - s));  // s beyond touching the contact
          }
          Next(Phase::kRetreat);
          break;
        }
        case Phase::kRetreat: {
          const Vec2 back = X.ToWorld(push_.q_pre_B);
          if ((back - p).norm() > kWaypointToleranceM && phase_steps_ <= kMaxRetreatSteps)
            return Move(robot, back);
          Next(finishing_ ? Phase::kHold : Phase::kPlan);
          break;
        }
        case Phase::kHold:
          return stay;
      }
    }
    return stay;
  }

 private:
  enum class Phase { kPlan, kApproach, kPush, kRetreat, kHold };

  struct Candidate {
    int edge = -1;
    Vec2 c_B, n_B;  // contact point on the edge and the push direction (the edge's inward normal)
    double tau = 0.0;
    Vec2 q_pre_B;  // pusher centre where the approach ends
    bool has_entry = false;
    Vec2 q_entry_B;  // a point on the approach line well clear of the block
    double u = 0.0, gain = 0.0, score = 0.0;
    std::vector<Vec2> path_B;
  };

  void Next(Phase phase) {
    phase_ = phase;
    phase_steps_ = 0;
  }

  static Vec2 OutwardNormal(const Vec2& a, const Vec2& b) {
    const Vec2 t = (b - a).normalized();
    return {t.y(), -t.x()};
  }

  // Moves the pusher straight towards target_W (ActionTowards clips each component on its own, which
  // would bend the path; here the whole step is scaled down instead).
  Eigen::VectorXf Move(const Robot& robot, const Vec2& target_W) const {
    const Eigen::Vector3d p = robot.X_WG().translation();
    Vec2 step = target_W - p.head<2>();
    const double max_step = robot.config().max_delta_pos_m;
    const double longest = step.cwiseAbs().maxCoeff();
    if (longest > max_step) step *= max_step / longest;
    return ActionTowards(robot, Eigen::Vector3d(p.x() + step.x(), p.y() + step.y(), p.z()), robot.yaw(), 0.0);
  }

  bool InWorkspace(const Pose2& X, const Vec2& q_B) const {
    const Vec2 q = X.ToWorld(q_B);
    return q.x() > ws_min_[0] + 0.002 && q.x() < ws_max_[0] - 0.002 && q.y() > ws_min_[1] + 0.002 &&
           q.y() < ws_max_[1] - 0.002;
  }

  // The weighted pose error (x_B, y_B, w * yaw) that the block still has to move.
  Eigen::Vector3d Error(const Pose2& X) const {
    const Vec2 e_B = X.Unrotate(target_.p - X.p);
    return {e_B.x(), e_B.y(), yaw_weight_m_ * WrapAngle(target_.yaw - X.yaw)};
  }

  // Predicted weighted motion of the block per metre pushed at c along n (ellipsoidal limit surface).
  Eigen::Vector3d MotionPerMetre(const Vec2& c_B, const Vec2& n_B) const {
    const double tau = Cross(c_B, n_B);
    const double c2 = c_m_ * c_m_;
    return Eigen::Vector3d(c2 * n_B.x(), c2 * n_B.y(), yaw_weight_m_ * tau) / (c2 + tau * tau);
  }

  // The push length that minimizes the predicted remaining error (<= 0: pushing here does not help).
  double UsefulPush(const Pose2& X, const Candidate& k) const {
    const Eigen::Vector3d D = MotionPerMetre(k.c_B, k.n_B);
    return Error(X).dot(D) / D.squaredNorm();
  }

  // The lever region of a contact, as an index into kModes: 0 the bar's left half, 1 its right half,
  // 2 the stem.
  int Region(const Candidate& k) const {
    if (task_->edge_part()[k.edge] != 0) return 2;
    return k.c_B.x() < 0.0 ? 0 : 1;
  }

  // Shortest path (block frame) from `start` to k's approach point q_pre_B (through the graph of corner
  // nodes and k's entry point) that keeps the pusher clear of the block; empty when there is none. The
  // waypoints exclude the start; *length is the path's length.
  std::vector<Vec2> PlanPath(const Pose2& X, const Vec2& start, const Candidate& k, double* length) const {
    const double r = pusher_radius_m_;
    std::vector<Vec2> prefix;
    Vec2 s = start;
    double d0 = DistanceToPolygon(poly_, s);
    if (d0 < r + 0.003) {
      // Touching (just after a push): step straight away from the nearest boundary point first.
      Vec2 nearest = s;
      double best = std::numeric_limits<double>::infinity();
      const int n = static_cast<int>(poly_.size());
      for (int i = 0; i < n; ++i) {
        const Vec2& a = poly_[i];
        const Vec2 ab = poly_[(i + 1) % n] - a;
        const Vec2 q = a + std::clamp((s - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0) * ab;
        if ((q - s).norm() < best) {
          best = (q - s).norm();
          nearest = q;
        }
      }
      const Vec2 away =
          Inside(poly_, s) || (s - nearest).norm() < 1e-9 ? s.normalized() : (s - nearest).normalized();
      s = nearest + away * (r + kPreContactM);
      prefix.push_back(s);
      d0 = DistanceToPolygon(poly_, s);
    }
    std::vector<Vec2> nodes = {s, k.q_pre_B};
    if (k.has_entry) nodes.push_back(k.q_entry_B);
    for (const Vec2& c : corner_nodes_B_) {
      if (InWorkspace(X, c)) nodes.push_back(c);
    }
    const int n = static_cast<int>(nodes.size());
    const double r_start = std::max(r + 0.0005, std::min(r + kTightClearanceM, d0 - 0.001));
    auto clear = [&](int i, int j) {
      const double need = (i == 0 || j == 0) ? r_start : r + kTightClearanceM - 1e-9;
      return SegmentDistanceToPolygon(poly_, nodes[i], nodes[j]) >= need;
    };
    std::vector<double> dist(n, std::numeric_limits<double>::infinity());
    std::vector<int> from(n, -1);
    std::vector<bool> done(n, false);
    dist[0] = 0.0;
    for (int it = 0; it < n; ++it) {
      int u = -1;
      for (int i = 0; i < n; ++i) {
        if (!done[i] && (u < 0 || dist[i] < dist[u])) u = i;
      }
      if (u < 0 || !std::isfinite(dist[u]) || u == 1) break;
      done[u] = true;
      for (int v = 0; v < n; ++v) {
        if (done[v]) continue;
        const double d = dist[u] + (nodes[v] - nodes[u]).norm();
        if (d < dist[v] && clear(u, v)) {
          dist[v] = d;
          from[v] = u;
        }
      }
    }
    if (!std::isfinite(dist[1])) return {};
    std::vector<Vec2> path;
    for (int v = 1; v != 0; v = from[v]) path.push_back(nodes[v]);
    std::reverse(path.begin(), path.end());
    path.insert(path.begin(), prefix.begin(), prefix.end());
    *length = dist[1] + (prefix.empty() ? 0.0 : (prefix[0] - start).norm());
    return path;
  }

  // Candidate contacts on edge i with their predicted gains.
  void AddCandidates(int i, const Pose2& X, const Eigen::Vector3d& E, bool restrict_mode,
                     std::vector<Candidate>* out) const {
    const int n = static_cast<int>(poly_.size());
    const Vec2& a = poly_[i];
    const Vec2& b = poly_[(i + 1) % n];
    const double len = (b - a).norm();
    const Vec2 t = (b - a) / len;
    const Vec2 n_in = -OutwardNormal(a, b);
    const double usable = len - 2.0 * kEdgeEndMarginM;
    if (usable < 0.0) return;
    std::vector<double> positions;
    const int count = 1 + static_cast<int>(std::floor(usable / kContactSpacingM));
    for (int j = 0; j < count; ++j) {
      positions.push_back(kEdgeEndMarginM + (count == 1 ? 0.5 * usable : usable * j / (count - 1)));
    }
    const double through_centroid = -a.dot(t);
    if (through_centroid > kEdgeEndMarginM && through_centroid < len - kEdgeEndMarginM) {
      positions.push_back(through_centroid);
    }
    const double r = pusher_radius_m_;
    for (double sp : positions) {
      Candidate k;
      k.edge = i;
      k.c_B = a + sp * t;
      k.n_B = n_in;
      k.tau = Cross(k.c_B, n_in);
      const Eigen::Vector3d D = MotionPerMetre(k.c_B, k.n_B);
      const double g = E.dot(D);
      if (g <= 0.0) continue;
      if (restrict_mode && std::abs(k.tau) > kRotationLever * c_m_ && Region(k) != mode_) continue;
      k.u = std::min(g / D.squaredNorm(), kMaxPushM);
      if (k.u < 2.0 * kStopPushM) continue;  // too little to be worth an approach
      k.gain = 2.0 * k.u * g - k.u * k.u * D.squaredNorm();
      // The pusher must touch this edge only, all along its last approach.
      bool ok = true;
      for (double e = 0.0; ok && e <= kPreContactM + 1e-12; e += 0.001) {
        ok = DistanceToPolygon(poly_, k.c_B - n_in * (r + e), i) >= r + 0.001;
      }
      k.q_pre_B = k.c_B - n_in * (r + kPreContactM);
      ok = ok && DistanceToPolygon(poly_, k.q_pre_B) >= r + kTightClearanceM - 1e-9;
      ok = ok && InWorkspace(X, k.q_pre_B) && InWorkspace(X, k.c_B - n_in * r);
      if (!ok) continue;
      for (double e = kPreContactM + 0.005; e < 0.3; e += 0.005) {
        const Vec2 q = k.c_B - n_in * (r + e);
        if (!InWorkspace(X, q)) break;
        if (DistanceToPolygon(poly_, q) >= r + kCornerClearanceM) {
          k.has_entry = SegmentDistanceToPolygon(poly_, k.q_pre_B, q) >= r + kTightClearanceM - 1e-9;
          k.q_entry_B = q;
          break;
        }
      }
      out->push_back(std::move(k));
    }
  }

  // Chooses the next push and its approach path; false when no push helps.
  bool Plan(const Pose2& X, const Vec2& p_W) {
    const Eigen::Vector3d E = Error(X);
    const Vec2 start_B = X.ToBody(p_W);
    const double max_step = task_->config().robot.max_delta_pos_m;
    for (bool restrict_mode : {true, false}) {
      std::vector<Candidate> candidates;
      for (int i = 0; i < static_cast<int>(poly_.size()); ++i)
        AddCandidates(i, X, E, restrict_mode, &candidates);
      std::stable_sort(candidates.begin(), candidates.end(),
                       [](const Candidate& a, const Candidate& b) { return a.gain > b.gain; });
      if (candidates.size() > kPathCandidates) candidates.resize(kPathCandidates);
      Candidate* best = nullptr;
      for (Candidate& k : candidates) {
        double length = 0.0;
        k.path_B = PlanPath(X, start_B, k, &length);
        if (k.path_B.empty()) continue;
        const double steps = length / max_step + k.u / kMaxPushStepM + kOverheadSteps;
        k.score = k.gain / steps;
        if (best == nullptr || k.score > best->score) best = &k;
      }
      if (best != nullptr) {
        push_ = *best;
        path_B_ = best->path_B;
        return true;
      }
    }
    return false;
  }

  const PushT* task_;
  std::vector<Vec2> poly_;
  std::vector<Vec2> corner_nodes_B_;
  double pusher_radius_m_ = 0.0;
  double c_m_ = 0.0;
  double yaw_weight_m_ = 0.0;
  double stop_coverage_ = 1.0, resume_coverage_ = 1.0;
  Pose2 target_;
  double ws_min_[3], ws_max_[3];

  int mode_ = 0;
  Phase phase_ = Phase::kPlan;
  bool finishing_ = false;
  int phase_steps_ = 0;
  Candidate push_;
  std::vector<Vec2> path_B_;
  std::size_t waypoint_ = 0;
  double pushed_m_ = 0.0;
};

}  // namespace

PushT::PushT(const TaskConfig& config) : Task(config) {
  const ObjectConfig& block = object("block");
  const std::vector<ShapePart> parts = BoxParts(block);
  footprint_B_ = Footprint(block, parts);
  area_m2_ = PolygonArea(footprint_B_);
  Vec2 centroid = Vec2::Zero();
  const int n = static_cast<int>(footprint_B_.size());
  for (int i = 0; i < n; ++i) {
    const Vec2& a = footprint_B_[i];
    const Vec2& b = footprint_B_[(i + 1) % n];
    centroid += (a + b) * Cross(a, b) / (6.0 * area_m2_);
  }
  if (centroid.norm() > 1e-4) {
    throw ConfigError(block.geometry.where,
                      "push_t: the block's parts must put the footprint's centroid at the object "
                      "origin (found it at (" +
                          std::to_string(centroid.x()) + ", " + std::to_string(centroid.y()) + ") m)");
  }
  double bottom = std::numeric_limits<double>::infinity();
  for (const ShapePart& p : parts) bottom = std::min(bottom, p.position_m[2] - 0.5 * p.size_m[2]);
  rest_height_m_ = -bottom;
  for (int i = 0; i < n; ++i) {
    const Vec2 m = 0.5 * (footprint_B_[i] + footprint_B_[(i + 1) % n]);
    int part = -1;
    for (std::size_t j = 0; j < parts.size() && part < 0; ++j) {
      const Pose2 X{Vec2(parts[j].position_m[0], parts[j].position_m[1]), parts[j].rpy_rad[2]};
      const Vec2 q = X.ToBody(m);
      if (std::abs(q.x()) <= 0.5 * parts[j].size_m[0] + 1e-9 &&
          std::abs(q.y()) <= 0.5 * parts[j].size_m[1] + 1e-9) {
        part = static_cast<int>(j);
      }
    }
    edge_part_.push_back(part);
  }
  const ObjectConfig& goal = object("goal");
  const std::vector<Vec2> goal_B = Footprint(goal, BoxParts(goal));
  const double mismatch = area_m2_ + PolygonArea(goal_B) - 2.0 * OverlapArea(footprint_B_, goal_B);
  if (mismatch > 1e-6 * area_m2_) {
    throw ConfigError(goal.geometry.where,
                      "push_t: the goal's footprint must equal the block's (their symmetric "
                      "difference is " +
                          std::to_string(mismatch) + " m^2)");
  }
  target_W_ = Transform(footprint_B_, PlanarOf(X_WTarget()));
}

TaskSpec PushT::Spec() {
  TaskSpec spec;
  spec.randomization = {
      {"block_offset_m", {0.08}, {0.15}, "distance of the block's centroid from the target position, metres"},
      {"block_direction_rad", {-M_PI}, {M_PI}, "direction of the block's offset from the target, radians"},
      {"block_yaw_rad", {-M_PI}, {M_PI}, "yaw of the block, radians"},
      {"pusher_xy_m",
       {-0.3, -0.3},
       {0.3, 0.3},
       "start x, y of the pusher, metres (redrawn until clear of the block)"},
  };
  spec.success = {
      {"coverage", 0.95, 0.5, 1.0, "fraction of the target footprint the block must cover"},
      {"target_x_m", 0.0, -0.3, 0.3, "target x of the block's centroid, metres"},
      {"target_y_m", 0.0, -0.3, 0.3, "target y of the block's centroid, metres"},
      {"target_yaw_rad", M_PI / 4, -M_PI, M_PI, "target yaw of the block, radians"},
  };
  spec.metrics = {"coverage", "position_error_m", "yaw_error_rad"};
  spec.objects = {"table", "block", "goal"};
  return spec;
}

Eigen::Isometry3d PushT::X_WTarget() const {
  return PlanarPose(success_param("target_x_m"), success_param("target_y_m"), rest_height_m_,
                    success_param("target_yaw_rad"));
}

void PushT::BuildScene(Scene* scene, Rng* rng) {
  const double offset = Sample("block_offset_m", rng)[0];
  const double direction = Sample("block_direction_rad", rng)[0];
  const double yaw = Sample("block_yaw_rad", rng)[0];
  const Eigen::Isometry3d X_WT = X_WTarget();
  const Eigen::Isometry3d X_WB =
      PlanarPose(X_WT.translation().x() + offset * std::cos(direction),
                 X_WT.translation().y() + offset * std::sin(direction), rest_height_m_, yaw);
  Eigen::Isometry3d X_WGoal = X_WT;
  X_WGoal.translation().z() = object("goal").position_m[2];
  AddObjects(config(), {{"block", X_WB}, {"goal", X_WGoal}}, scene);
  const RobotConfig& rc = config().robot;
  const Pose2 block = PlanarOf(X_WB);
  for (int attempt = 0;; ++attempt) {
    if (attempt == 1000) {
      throw ConfigError({config().source_file, 0, 0},
                        "push_t: randomization.pusher_xy_m leaves no start clear of the block");
    }
    const std::vector<double> xy = Sample("pusher_xy_m", rng);
    const Vec2 q_B = block.ToBody(Vec2(xy[0], xy[1]));
    if (DistanceToPolygon(footprint_B_, q_B) >= rc.pusher_radius_m + 0.01) {
      scene->robot().ResetPose(Eigen::Vector3d(xy[0], xy[1], rc.home_position_m[2]), rc.home_yaw_rad);
      break;
    }
  }
}

double PushT::Coverage(const Eigen::Isometry3d& X_WB) const {
  const double overlap = OverlapArea(Transform(footprint_B_, PlanarOf(X_WB)), target_W_);
  return std::clamp(overlap / area_m2_, 0.0, 1.0);
}

bool PushT::Success(const Scene& scene) const {
  return Coverage(scene.X_WO("block")) >= success_param("coverage");
}

bool PushT::Failed(const Scene& scene, std::string* why) const {
  const Eigen::Isometry3d X_WB = scene.X_WO("block");
  if (X_WB.translation().z() < 0.0) {
    *why = "the block fell off the table";
    return true;
  }
  if (X_WB.linear()(2, 2) < std::cos(kMaxTiltRad)) {
    *why = "the block tipped over";
    return true;
  }
  return false;
}

std::map<std::string, double> PushT::Metrics(const Scene& scene) const {
  const Eigen::Isometry3d X_WB = scene.X_WO("block");
  const Eigen::Isometry3d X_WT = X_WTarget();
  return {{"coverage", Coverage(X_WB)},
          {"position_error_m", (X_WB.translation() - X_WT.translation()).head<2>().norm()},
          {"yaw_error_rad", std::abs(WrapAngle(YawOf(X_WB) - YawOf(X_WT)))}};
}

Eigen::VectorXf PushT::PrivilegedState(const Scene& scene) const {
  const Eigen::Isometry3d X_WB = scene.X_WO("block");
  const Pose2 block = PlanarOf(X_WB);
  const Pose2 target = PlanarOf(X_WTarget());
  const Vec2 p_BP = block.ToBody(scene.robot().X_WG().translation().head<2>());
  Eigen::VectorXf s(9);
  s << static_cast<float>(block.p.x()), static_cast<float>(block.p.y()),
      static_cast<float>(std::sin(block.yaw)), static_cast<float>(std::cos(block.yaw)),
      static_cast<float>(block.p.x() - target.p.x()), static_cast<float>(block.p.y() - target.p.y()),
      static_cast<float>(WrapAngle(block.yaw - target.yaw)), static_cast<float>(p_BP.x()),
      static_cast<float>(p_BP.y());
  return s;
}

std::unique_ptr<Expert> PushT::MakeExpert() const { return std::make_unique<PushTExpert>(this); }

}  // namespace difftop
