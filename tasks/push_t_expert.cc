#include "tasks/push_t_expert.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>

#include "tasks/common.h"
#include "tasks/push_t.h"

namespace difftop {
namespace {

using planar::Cross;
using planar::DistanceToPolygon;
using planar::Pose2;
using planar::SegmentDistanceToPolygon;
using Vec2 = planar::Vec2;

constexpr double kTightClearanceM = 0.005;   // pusher surface to block along every path segment
constexpr double kCornerClearanceM = 0.015;  // graph nodes: offset of the pusher surface from convex corners
constexpr double kPreContactM = 0.006;  // the approach stops this far (surface to surface) from the contact
constexpr double kTouchingM = 0.003;    // a path starting closer (surface to block) first steps off the block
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
constexpr std::size_t kPathCandidates = 8;    // candidates (best predicted gain first) that get a path
constexpr double kOverheadSteps = 3.0;        // steps per push besides the path and the push itself
constexpr double kCoverageMargin = 0.02;      // stop at success.coverage + this (at most 0.995)
constexpr double kResumeMargin = 0.005;       // a held block is pushed again below success.coverage + this
constexpr double kWorkspaceMarginM = 0.002;
// Phases hand over within one control step; every cycle through them moves the pusher, so a few passes
// always suffice.
constexpr int kMaxPhasePasses = 8;

const std::array<const char*, 3> kModes = {"bar_left", "bar_right", "stem"};

// Coverage-equivalent length of one radian (metres): the coverage lost per radian of yaw error over the
// coverage lost per metre of position error, by finite differences at the target.
double YawWeight(const PushT& task) {
  const Eigen::Isometry3d X_WT = task.X_WTarget();
  const double dt = 1e-3, dr = 1e-2;
  const double loss_x = 1.0 - task.Coverage(X_WT * PlanarPose(dt, 0, 0, 0));
  const double loss_y = 1.0 - task.Coverage(X_WT * PlanarPose(0, dt, 0, 0));
  const double loss_r = 1.0 - task.Coverage(X_WT * PlanarPose(0, 0, 0, dr));
  return (loss_r / dr) / (0.5 * (loss_x + loss_y) / dt);
}

// Dijkstra from node 0 to node 1 over the complete graph of `nodes` (edge lengths: distances), using
// only the edges `clear` accepts (asked lazily, when an edge would shorten a path). The node indices of
// the shortest path, without 0; empty when node 1 is unreachable. *length is the path's length.
std::vector<int> ShortestPath(const std::vector<Vec2>& nodes, const std::function<bool(int, int)>& clear,
                              double* length) {
  const int n = static_cast<int>(nodes.size());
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
  std::vector<int> path;
  for (int v = 1; v != 0; v = from[v]) path.push_back(v);
  std::reverse(path.begin(), path.end());
  *length = dist[1];
  return path;
}

}  // namespace

PushTExpert::PushTExpert(const PushT* task) : task_(task) {
  const TaskConfig& config = task->config();
  poly_ = task->footprint_B();
  pusher_radius_m_ = config.robot.pusher_radius_m;
  corner_nodes_B_ = planar::OffsetConvexCorners(poly_, pusher_radius_m_ + kCornerClearanceM);
  // Limit-surface length c: the footprint's radius of gyration about its centroid (B's origin).
  c_m_ = std::sqrt(planar::PolarMoment(poly_) / task->footprint_area_m2());
  yaw_weight_m_ = YawWeight(*task);
  stop_coverage_ = std::min(0.995, task->success_param("coverage") + kCoverageMargin);
  resume_coverage_ = task->success_param("coverage") + kResumeMargin;
  target_ = planar::PlanarOf(task->X_WTarget());
  for (int i = 0; i < 3; ++i) {
    ws_min_[i] = config.robot.workspace_min_m[i];
    ws_max_[i] = config.robot.workspace_max_m[i];
  }
}

void PushTExpert::Reset(Rng* rng) {
  mode_ = static_cast<int>(rng->UniformInt(kModes.size()));
  phase_ = Phase::kPlan;
  finishing_ = false;
}

std::string PushTExpert::mode() const { return kModes[mode_]; }

// ---------------------------------------------------------------------------------------------------
// Act and its phases.

Eigen::VectorXf PushTExpert::Act(const Scene& scene) {
  const Robot& robot = scene.robot();
  const Eigen::Isometry3d X_WB = scene.X_WO("block");
  const View v{robot, planar::PlanarOf(X_WB), robot.X_WG().translation().head<2>()};
  FinishOrResume(task_->Coverage(X_WB));
  ++phase_steps_;
  for (int pass = 0; pass < kMaxPhasePasses; ++pass) {
    if (std::optional<Eigen::VectorXf> action = StepPhase(v)) return *action;
  }
  return Stay(robot);
}

void PushTExpert::FinishOrResume(double coverage) {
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
}

std::optional<Eigen::VectorXf> PushTExpert::StepPhase(const View& v) {
  switch (phase_) {
    case Phase::kPlan:
      return StepPlan(v);
    case Phase::kApproach:
      return StepApproach(v);
    case Phase::kPush:
      return StepPush(v);
    case Phase::kRetreat:
      return StepRetreat(v);
    case Phase::kHold:
      return Stay(v.robot);
  }
  return Stay(v.robot);
}

std::optional<Eigen::VectorXf> PushTExpert::StepPlan(const View& v) {
  if (!Plan(v.X, v.p_W)) return Stay(v.robot);
  Next(Phase::kApproach);
  waypoint_ = 0;
  return std::nullopt;
}

std::optional<Eigen::VectorXf> PushTExpert::StepApproach(const View& v) {
  while (waypoint_ < path_B_.size() &&
         (v.X.ToWorld(path_B_[waypoint_]) - v.p_W).norm() <= kWaypointToleranceM) {
    ++waypoint_;
  }
  if (waypoint_ < path_B_.size() && phase_steps_ <= kMaxApproachSteps) {
    return Move(v.robot, v.X.ToWorld(path_B_[waypoint_]));
  }
  Next(Phase::kPush);
  pushed_m_ = 0.0;
  return std::nullopt;
}

std::optional<Eigen::VectorXf> PushTExpert::StepPush(const View& v) {
  const double u = UsefulPush(v.X, push_);
  if (u >= kStopPushM && pushed_m_ < kMaxPushM && phase_steps_ <= kMaxPushSteps) {
    const double s = std::clamp(u, kMinPushStepM, kMaxPushStepM);
    pushed_m_ += s;
    const Vec2 c_W = v.X.ToWorld(push_.c_B), n_W = v.X.Rotate(push_.n_B);
    return Move(v.robot, c_W - n_W * (pusher_radius_m_ - s));  // s beyond touching the contact
  }
  Next(Phase::kRetreat);
  return std::nullopt;
}

std::optional<Eigen::VectorXf> PushTExpert::StepRetreat(const View& v) {
  const Vec2 back = v.X.ToWorld(push_.q_pre_B);
  if ((back - v.p_W).norm() > kWaypointToleranceM && phase_steps_ <= kMaxRetreatSteps)
    return Move(v.robot, back);
  Next(finishing_ ? Phase::kHold : Phase::kPlan);
  return std::nullopt;
}

Eigen::VectorXf PushTExpert::Stay(const Robot& robot) const {
  return robot.config().HoldAction(robot.X_WG().translation());
}

void PushTExpert::Next(Phase phase) {
  phase_ = phase;
  phase_steps_ = 0;
}

// ---------------------------------------------------------------------------------------------------
// The model.

// ActionTowards clips each component on its own, which would bend the path; here the whole step is
// scaled down instead.
Eigen::VectorXf PushTExpert::Move(const Robot& robot, const Vec2& target_W) const {
  const Eigen::Vector3d p = robot.X_WG().translation();
  Vec2 step = target_W - p.head<2>();
  const double max_step = robot.config().max_delta_pos_m;
  const double longest = step.cwiseAbs().maxCoeff();
  if (longest > max_step) step *= max_step / longest;
  return ActionTowards(robot, Eigen::Vector3d(p.x() + step.x(), p.y() + step.y(), p.z()), robot.yaw(), 0.0);
}

bool PushTExpert::InWorkspace(const Pose2& X, const Vec2& q_B) const {
  const Vec2 q = X.ToWorld(q_B);
  return q.x() > ws_min_[0] + kWorkspaceMarginM && q.x() < ws_max_[0] - kWorkspaceMarginM &&
         q.y() > ws_min_[1] + kWorkspaceMarginM && q.y() < ws_max_[1] - kWorkspaceMarginM;
}

Eigen::Vector3d PushTExpert::Error(const Pose2& X) const {
  const Vec2 e_B = X.Unrotate(target_.p - X.p);
  return {e_B.x(), e_B.y(), yaw_weight_m_ * WrapAngle(target_.yaw - X.yaw)};
}

Eigen::Vector3d PushTExpert::MotionPerMetre(const Vec2& c_B, const Vec2& n_B) const {
  const double tau = Cross(c_B, n_B);
  const double c2 = c_m_ * c_m_;
  return Eigen::Vector3d(c2 * n_B.x(), c2 * n_B.y(), yaw_weight_m_ * tau) / (c2 + tau * tau);
}

double PushTExpert::UsefulPush(const Pose2& X, const Candidate& k) const {
  const Eigen::Vector3d D = MotionPerMetre(k.c_B, k.n_B);
  return Error(X).dot(D) / D.squaredNorm();
}

int PushTExpert::Region(const Candidate& k) const {
  if (task_->edge_part()[k.edge] != 0) return 2;
  return k.c_B.x() < 0.0 ? 0 : 1;
}

// ---------------------------------------------------------------------------------------------------
// The planner.

bool PushTExpert::Plan(const Pose2& X, const Vec2& p_W) {
  const Eigen::Vector3d E = Error(X);
  const Vec2 start_B = X.ToBody(p_W);
  for (bool restrict_mode : {true, false}) {
    std::vector<Candidate> candidates = Candidates(X, E, restrict_mode);
    std::stable_sort(candidates.begin(), candidates.end(),
                     [](const Candidate& a, const Candidate& b) { return a.gain > b.gain; });
    if (candidates.size() > kPathCandidates) candidates.resize(kPathCandidates);
    if (const Candidate* best = BestWithPath(X, start_B, &candidates)) {
      push_ = *best;
      path_B_ = best->path_B;
      return true;
    }
  }
  return false;
}

PushTExpert::Candidate* PushTExpert::BestWithPath(const Pose2& X, const Vec2& start_B,
                                                  std::vector<Candidate>* candidates) const {
  const double max_step = task_->config().robot.max_delta_pos_m;
  Candidate* best = nullptr;
  for (Candidate& k : *candidates) {
    double length = 0.0;
    k.path_B = PlanPath(X, start_B, k, &length);
    if (k.path_B.empty()) continue;
    const double steps = length / max_step + k.u / kMaxPushStepM + kOverheadSteps;
    k.score = k.gain / steps;
    if (best == nullptr || k.score > best->score) best = &k;
  }
  return best;
}

std::vector<PushTExpert::Candidate> PushTExpert::Candidates(const Pose2& X, const Eigen::Vector3d& E,
                                                            bool restrict_mode) const {
  std::vector<Candidate> out;
  const int n = static_cast<int>(poly_.size());
  for (int i = 0; i < n; ++i) {
    const Vec2& a = poly_[i];
    const Vec2& b = poly_[(i + 1) % n];
    const Vec2 t = (b - a) / (b - a).norm();
    const Vec2 n_in = -planar::OutwardNormal(a, b);
    for (double s : ContactPositions(a, b)) {
      std::optional<Candidate> k = PredictPush(i, a + s * t, n_in, E, restrict_mode);
      if (!k || !ApproachIsClear(X, &*k)) continue;
      FindEntry(X, &*k);
      out.push_back(std::move(*k));
    }
  }
  return out;
}

std::vector<double> PushTExpert::ContactPositions(const Vec2& a, const Vec2& b) {
  const double len = (b - a).norm();
  const Vec2 t = (b - a) / len;
  const double usable = len - 2.0 * kEdgeEndMarginM;
  if (usable < 0.0) return {};
  std::vector<double> positions;
  const int count = 1 + static_cast<int>(std::floor(usable / kContactSpacingM));
  for (int j = 0; j < count; ++j) {
    positions.push_back(kEdgeEndMarginM + (count == 1 ? 0.5 * usable : usable * j / (count - 1)));
  }
  const double through_centroid = -a.dot(t);
  if (through_centroid > kEdgeEndMarginM && through_centroid < len - kEdgeEndMarginM) {
    positions.push_back(through_centroid);
  }
  return positions;
}

std::optional<PushTExpert::Candidate> PushTExpert::PredictPush(int edge, const Vec2& c_B, const Vec2& n_in,
                                                               const Eigen::Vector3d& E,
                                                               bool restrict_mode) const {
  Candidate k;
  k.edge = edge;
  k.c_B = c_B;
  k.n_B = n_in;
  k.tau = Cross(k.c_B, n_in);
  const Eigen::Vector3d D = MotionPerMetre(k.c_B, k.n_B);
  const double g = E.dot(D);
  if (g <= 0.0) return std::nullopt;
  if (restrict_mode && std::abs(k.tau) > kRotationLever * c_m_ && Region(k) != mode_) return std::nullopt;
  k.u = std::min(g / D.squaredNorm(), kMaxPushM);
  if (k.u < 2.0 * kStopPushM) return std::nullopt;  // too little to be worth an approach
  k.gain = 2.0 * k.u * g - k.u * k.u * D.squaredNorm();
  return k;
}

bool PushTExpert::ApproachIsClear(const Pose2& X, Candidate* k) const {
  const double r = pusher_radius_m_;
  // The pusher must touch this edge only, all along its last approach.
  bool ok = true;
  for (double e = 0.0; ok && e <= kPreContactM + 1e-12; e += 0.001) {
    ok = planar::DistanceToPolygonExceptEdge(poly_, k->c_B - k->n_B * (r + e), k->edge) >= r + 0.001;
  }
  k->q_pre_B = k->c_B - k->n_B * (r + kPreContactM);
  ok = ok && DistanceToPolygon(poly_, k->q_pre_B) >= r + kTightClearanceM - 1e-9;
  return ok && InWorkspace(X, k->q_pre_B) && InWorkspace(X, k->c_B - k->n_B * r);
}

void PushTExpert::FindEntry(const Pose2& X, Candidate* k) const {
  const double r = pusher_radius_m_;
  for (double e = kPreContactM + 0.005; e < 0.3; e += 0.005) {
    const Vec2 q = k->c_B - k->n_B * (r + e);
    if (!InWorkspace(X, q)) return;
    if (DistanceToPolygon(poly_, q) >= r + kCornerClearanceM) {
      k->has_entry = SegmentDistanceToPolygon(poly_, k->q_pre_B, q) >= r + kTightClearanceM - 1e-9;
      k->q_entry_B = q;
      return;
    }
  }
}

std::vector<Vec2> PushTExpert::PlanPath(const Pose2& X, const Vec2& start, const Candidate& k,
                                        double* length) const {
  const double r = pusher_radius_m_;
  const PathStart from = LeaveContact(start);
  const std::vector<Vec2> nodes = GraphNodes(X, from.s, k);
  // Segments from the start may be as tight as the start itself (at least 0.5 mm of clearance).
  const double r_start = std::max(r + 0.0005, std::min(r + kTightClearanceM, from.clearance - 0.001));
  const auto clear = [&](int i, int j) {
    const double need = (i == 0 || j == 0) ? r_start : r + kTightClearanceM - 1e-9;
    return SegmentDistanceToPolygon(poly_, nodes[i], nodes[j]) >= need;
  };
  double graph_length = 0.0;
  const std::vector<int> route = ShortestPath(nodes, clear, &graph_length);
  if (route.empty()) return {};
  std::vector<Vec2> path = from.prefix;
  for (int v : route) path.push_back(nodes[v]);
  *length = graph_length + (from.prefix.empty() ? 0.0 : (from.prefix[0] - start).norm());
  return path;
}

PushTExpert::PathStart PushTExpert::LeaveContact(const Vec2& start) const {
  const double r = pusher_radius_m_;
  PathStart out{start, DistanceToPolygon(poly_, start), {}};
  if (out.clearance >= r + kTouchingM) return out;
  // Touching (just after a push): step straight away from the nearest boundary point first.
  const Vec2 nearest = planar::NearestBoundaryPoint(poly_, start);
  const Vec2 away = planar::Inside(poly_, start) || (start - nearest).norm() < 1e-9
                        ? start.normalized()
                        : (start - nearest).normalized();
  out.s = nearest + away * (r + kPreContactM);
  out.prefix.push_back(out.s);
  out.clearance = DistanceToPolygon(poly_, out.s);
  return out;
}

std::vector<Vec2> PushTExpert::GraphNodes(const Pose2& X, const Vec2& s, const Candidate& k) const {
  std::vector<Vec2> nodes = {s, k.q_pre_B};
  if (k.has_entry) nodes.push_back(k.q_entry_B);
  for (const Vec2& c : corner_nodes_B_) {
    if (InWorkspace(X, c)) nodes.push_back(c);
  }
  return nodes;
}

}  // namespace difftop
