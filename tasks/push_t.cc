#include "tasks/push_t.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "core/errors.h"
#include "tasks/common.h"
#include "tasks/push_t_expert.h"
#include "tasks/push_t_geometry.h"

namespace difftop {
namespace {

using planar::Pose2;
using planar::Ring;
using Vec2 = planar::Vec2;

constexpr double kMaxTiltRad = 0.5;  // Failed(): the block's z axis this far from vertical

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
Ring Footprint(const ObjectConfig& o, const std::vector<ShapePart>& parts) {
  std::vector<Ring> rects;
  for (const ShapePart& p : parts) {
    const Pose2 X{Vec2(p.position_m[0], p.position_m[1]), p.rpy_rad[2]};
    rects.push_back(planar::Rectangle(p.size_m[0], p.size_m[1], X));
  }
  const std::vector<planar::UnionPiece> pieces = planar::Union(rects);
  if (pieces.size() != 1 || pieces[0].holes != 0) {
    throw ConfigError(o.geometry.where, "push_t: the parts of object '" + o.name +
                                            "' must form one connected footprint without holes (found " +
                                            std::to_string(pieces.size()) + " pieces)");
  }
  return planar::WithoutCollinearVertices(pieces[0].outer);
}

/// For each edge of the footprint: the index of the part whose rectangle holds the edge's midpoint.
std::vector<int> EdgeParts(const Ring& footprint, const std::vector<ShapePart>& parts) {
  std::vector<int> edge_part;
  const int n = static_cast<int>(footprint.size());
  for (int i = 0; i < n; ++i) {
    const Vec2 m = 0.5 * (footprint[i] + footprint[(i + 1) % n]);
    int part = -1;
    for (std::size_t j = 0; j < parts.size() && part < 0; ++j) {
      const Pose2 X{Vec2(parts[j].position_m[0], parts[j].position_m[1]), parts[j].rpy_rad[2]};
      const Vec2 q = X.ToBody(m);
      if (std::abs(q.x()) <= 0.5 * parts[j].size_m[0] + 1e-9 &&
          std::abs(q.y()) <= 0.5 * parts[j].size_m[1] + 1e-9) {
        part = static_cast<int>(j);
      }
    }
    edge_part.push_back(part);
  }
  return edge_part;
}

}  // namespace

PushT::PushT(const TaskConfig& config) : Task(config) {
  const ObjectConfig& block = object("block");
  const std::vector<ShapePart> parts = BoxParts(block);
  footprint_B_ = Footprint(block, parts);
  area_m2_ = planar::Area(footprint_B_);
  const Vec2 centroid = planar::Centroid(footprint_B_);
  if (centroid.norm() > 1e-4) {
    throw ConfigError(block.geometry.where,
                      "push_t: the block's parts must put the footprint's centroid at the object "
                      "origin (found it at (" +
                          std::to_string(centroid.x()) + ", " + std::to_string(centroid.y()) + ") m)");
  }
  double bottom = std::numeric_limits<double>::infinity();
  for (const ShapePart& p : parts) bottom = std::min(bottom, p.position_m[2] - 0.5 * p.size_m[2]);
  rest_height_m_ = -bottom;
  edge_part_ = EdgeParts(footprint_B_, parts);
  const ObjectConfig& goal = object("goal");
  const Ring goal_B = Footprint(goal, BoxParts(goal));
  const double mismatch = area_m2_ + planar::Area(goal_B) - 2.0 * planar::OverlapArea(footprint_B_, goal_B);
  if (mismatch > 1e-6 * area_m2_) {
    throw ConfigError(goal.geometry.where,
                      "push_t: the goal's footprint must equal the block's (their symmetric "
                      "difference is " +
                          std::to_string(mismatch) + " m^2)");
  }
  target_W_ = planar::Transform(footprint_B_, planar::PlanarOf(X_WTarget()));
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
  const Pose2 block = planar::PlanarOf(X_WB);
  for (int attempt = 0;; ++attempt) {
    if (attempt == 1000) {
      throw ConfigError({config().source_file, 0, 0},
                        "push_t: randomization.pusher_xy_m leaves no start clear of the block");
    }
    const std::vector<double> xy = Sample("pusher_xy_m", rng);
    const Vec2 q_B = block.ToBody(Vec2(xy[0], xy[1]));
    if (planar::DistanceToPolygon(footprint_B_, q_B) >= rc.pusher_radius_m + 0.01) {
      scene->robot().ResetPose(Eigen::Vector3d(xy[0], xy[1], rc.home_position_m[2]), rc.home_yaw_rad);
      break;
    }
  }
}

double PushT::Coverage(const Eigen::Isometry3d& X_WB) const {
  const double overlap =
      planar::OverlapArea(planar::Transform(footprint_B_, planar::PlanarOf(X_WB)), target_W_);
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

double PushT::DenseReward(const Scene& scene) const {
  if (Success(scene)) return 1.0;
  const Eigen::Isometry3d X_WB = scene.X_WO("block");
  const Eigen::Isometry3d X_WT = X_WTarget();
  const Vec2 p_BP = planar::PlanarOf(X_WB).ToBody(scene.robot().X_WG().translation().head<2>());
  const double gap = planar::DistanceToPolygon(footprint_B_, p_BP) - config().robot.pusher_radius_m;
  const double position_error = (X_WB.translation() - X_WT.translation()).head<2>().norm();
  const double yaw_error = std::abs(WrapAngle(YawOf(X_WB) - YawOf(X_WT)));
  const double cover = std::clamp(Coverage(X_WB) / success_param("coverage"), 0.0, 1.0);
  return 0.1 * ReachReward(gap) + 0.3 * ReachReward(position_error + 0.05 * yaw_error) + 0.6 * cover;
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
  const Pose2 block = planar::PlanarOf(X_WB);
  const Pose2 target = planar::PlanarOf(X_WTarget());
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
