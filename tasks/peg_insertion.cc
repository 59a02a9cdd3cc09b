#include "tasks/peg_insertion.h"

#include <algorithm>
#include <cmath>

#include "core/errors.h"
#include "tasks/common.h"

namespace difftop {
namespace {

constexpr double kQuarterTurn = M_PI / 2;
constexpr double kSeparationMarginM = 0.03;  // between the footprints' circumscribed circles
constexpr int kPlacementTries = 1000;
constexpr double kMinWallM = 0.005;
constexpr double kFingerSpareM = 0.01;     // open fingers clear the widest peg by this much in all
constexpr double kGraspBelowTopM = 0.013;  // TCP below the peg's top when grasping

Eigen::Vector4f Quaternion(const Eigen::Isometry3d& X) {
  Eigen::Quaterniond q(X.linear());
  if (q.w() < 0) q.coeffs() = -q.coeffs();  // one sign per orientation
  return q.coeffs().cast<float>();          // (x, y, z, w)
}

SourceLocation Where(const SourceLocation& where, const TaskConfig& config) {
  SourceLocation w = where;
  if (w.file.empty()) w.file = config.source_file;
  return w;
}

// The scripted expert (peg_insertion.h, "Expert"). One function per phase; each returns the phase's action
// for this control step and moves to the next phase (Next) when its exit condition holds:
//   kApproach -> kDescend   the TCP is 6 cm above the grasp point at the grasp yaw
//   kDescend  -> kClose     the TCP reached the grasp point (or 20 steps)
//   kClose    -> kLift      5 steps of closing
//   kLift     -> kAlign     the peg's bottom is (about) 3 cm above the hole's top
//   kAlign    -> kInsert    the bottom is 1.5 cm above the hole's axis, within 1 mm and 0.02 rad
//   kInsert   -> kRelease   full depth, or deep enough and stalled
//   kInsert   -> kBackOff   stalled short of the required depth (or 30 steps): retry with a wiggle
//   kBackOff  -> kAlign     the bottom is back 1 cm above the hole (or 6 steps)
//   kRelease  -> kRetreat   2 steps of opening
//   kRetreat                up, open, for the rest of the episode
class PegInsertionExpert : public Expert {
 public:
  explicit PegInsertionExpert(const PegInsertion* task) : task_(task) {}
  void Reset(Rng* rng) override {
    rng_ = rng->Fork(1);
    phase_ = Phase::kApproach;
    phase_steps_ = 0;
    retries_ = 0;
    grasp_yaw_set_ = false;
    wiggle_ = 0.0;
  }
  Eigen::VectorXf Act(const Scene& scene) override {
    const View v = Observe(scene);
    ++phase_steps_;
    switch (phase_) {
      case Phase::kApproach:
        return Approach(v);
      case Phase::kDescend:
        return Descend(v);
      case Phase::kClose:
        return Close(v);
      case Phase::kLift:
        return Lift(v);
      case Phase::kAlign:
        return Align(v);
      case Phase::kInsert:
        return Insert(v);
      case Phase::kBackOff:
        return BackOff(v);
      case Phase::kRelease:
        return Release(v);
      case Phase::kRetreat:
        return Retreat(v);
    }
    return ActionTowards(v.robot, v.p_tcp, v.robot.yaw(), -1.0);
  }

 private:
  enum class Phase { kApproach, kDescend, kClose, kLift, kAlign, kInsert, kBackOff, kRelease, kRetreat };

  // What one control step sees (world frame).
  struct View {
    const Robot& robot;
    Eigen::Isometry3d X_WP;    // the peg
    Eigen::Vector3d p_tcp;     // the TCP
    Eigen::Vector3d p_bottom;  // the centre of the peg's bottom face
    Eigen::Vector3d p_hole;    // the centre of the hole's top opening
    double depth = 0.0;        // InsertionDepth
    double peg_yaw = 0.0;
    double yaw_error = 0.0;  // the yaw change that turns the peg's faces parallel to the hole's
    // TCP target that moves the peg's bottom-face centre to p (the grasp is rigid).
    Eigen::Vector3d TcpForBottom(const Eigen::Vector3d& p) const { return p_tcp + (p - p_bottom); }
  };

  View Observe(const Scene& scene) const {
    const Eigen::Isometry3d X_WP = scene.X_WO("peg");
    const Eigen::Isometry3d X_WH = task_->X_WH(scene);
    const double peg_yaw = YawOf(X_WP);
    return View{scene.robot(), X_WP, scene.robot().X_WG().translation(), task_->PegBottom(scene),
                X_WH.translation(), task_->InsertionDepth(scene), peg_yaw,
                // Quarter-turn symmetry: the nearest of the hole's four face directions.
                NearestSymmetricYaw(YawOf(X_WH), kQuarterTurn, peg_yaw) - peg_yaw};
  }

  // Above the grasp point, at the grasp yaw (chosen once, on the first step), gripper open.
  Eigen::VectorXf Approach(const View& v) {
    if (!grasp_yaw_set_) {
      grasp_yaw_ = GraspYaw(v.peg_yaw, v.robot.yaw());
      grasp_yaw_set_ = true;
    }
    const double yaw = NearestSymmetricYaw(v.peg_yaw, kQuarterTurn, grasp_yaw_);
    const Eigen::Vector3d above = GraspPoint(v.X_WP) + Eigen::Vector3d(0, 0, 0.06);
    if ((above - v.p_tcp).head<2>().norm() < 0.003 && std::abs(WrapAngle(yaw - v.robot.yaw())) < 0.03 &&
        std::abs(above.z() - v.p_tcp.z()) < 0.02) {
      Next(Phase::kDescend);
    }
    return ActionTowards(v.robot, above, yaw, -1.0);
  }

  // Down to the grasp point, open.
  Eigen::VectorXf Descend(const View& v) {
    const double yaw = NearestSymmetricYaw(v.peg_yaw, kQuarterTurn, grasp_yaw_);
    const Eigen::Vector3d grasp = GraspPoint(v.X_WP);
    if (std::abs(v.p_tcp.z() - grasp.z()) < 0.003 || phase_steps_ > 20) Next(Phase::kClose);
    return ActionTowards(v.robot, grasp, yaw, -1.0, 0.8);
  }

  // Close in place.
  Eigen::VectorXf Close(const View& v) {
    if (phase_steps_ > 5) Next(Phase::kLift);
    return ActionTowards(v.robot, v.p_tcp, v.robot.yaw(), 1.0, 0.0);
  }

  // Straight up until the peg's bottom is 3 cm above the hole's top.
  Eigen::VectorXf Lift(const View& v) {
    const double z = v.TcpForBottom(v.p_hole + Eigen::Vector3d(0, 0, 0.03)).z();
    if (v.p_tcp.z() > z - 0.01) Next(Phase::kAlign);
    return ActionTowards(v.robot, Eigen::Vector3d(v.p_tcp.x(), v.p_tcp.y(), z), v.robot.yaw(), 1.0, 0.8);
  }

  // The peg's bottom 1.5 cm above the hole's axis, its faces turned parallel to the hole's.
  Eigen::VectorXf Align(const View& v) {
    const Eigen::Vector3d above = v.p_hole + Eigen::Vector3d(0, 0, 0.015);
    const double xy_error = (v.p_bottom - v.p_hole).head<2>().norm();
    if (xy_error < 0.001 && std::abs(v.yaw_error) < 0.02 && std::abs(v.p_bottom.z() - above.z()) < 0.003) {
      Next(Phase::kInsert);
      last_depth_ = v.depth;
    }
    return ActionTowards(v.robot, v.TcpForBottom(above), v.robot.yaw() + v.yaw_error, 1.0);
  }

  // Descend in 4 mm leads, correcting every step (guarded entry, then the axis servo), until full depth
  // (release) or a stall (release when deep enough, else back off and retry).
  Eigen::VectorXf Insert(const View& v) {
    if (!Entered(v)) return HoldAboveOpening(v);
    UpdateStall(v.depth);
    const double required = task_->success_param("insertion_depth_m");
    const bool full = v.depth > task_->hole_depth() - 0.003;
    if (full || (v.depth > required + 0.003 && stalled_steps_ >= 2)) {
      Next(Phase::kRelease);
    } else if (stalled_steps_ >= 2 || phase_steps_ > 30) {
      ++retries_;
      wiggle_ = 0.02 * std::min(retries_, 3) * (rng_.Bernoulli(0.5) ? 1.0 : -1.0);
      Next(Phase::kBackOff);
    }
    return InsertStep(v);
  }

  // Guarded entry: the peg enters only while aligned (or once its bottom is 3 mm in).
  static bool Entered(const View& v) {
    const double xy_error = (v.p_bottom - v.p_hole).head<2>().norm();
    return !(v.depth < 0.003 && (xy_error > 0.0015 || std::abs(v.yaw_error) > 0.03));
  }

  // Above the opening: hold at the bottom's height (at least 2 mm above the top) and re-align.
  Eigen::VectorXf HoldAboveOpening(const View& v) {
    last_depth_ = v.depth;
    stalled_steps_ = 0;
    const Eigen::Vector3d hold(v.p_hole.x(), v.p_hole.y(), std::max(v.p_bottom.z(), v.p_hole.z() + 0.002));
    return ActionTowards(v.robot, v.TcpForBottom(hold), v.robot.yaw() + v.yaw_error, 1.0);
  }

  // Counts the steps without 0.5 mm of progress.
  void UpdateStall(double depth) {
    const bool progressing = depth - last_depth_ > 0.0005;
    last_depth_ = depth;
    stalled_steps_ = progressing ? 0 : stalled_steps_ + 1;
  }

  // One descent step: the target 4 mm below the TCP's actual height, centred on the hole's axis.
  Eigen::VectorXf InsertStep(const View& v) const {
    // After a retry, a small yaw wiggle (alternating every step) helps a wedged peg slide in.
    const double wiggle = phase_steps_ % 2 == 0 ? wiggle_ : -wiggle_;
    // Once the bottom is in the hole, servo the peg's axis at the TCP's height (not the bottom) onto the
    // hole's axis: the walls then hold the bottom while the grasp pivots a tilted peg upright.
    const Eigen::Vector3d axis = v.X_WP.linear().col(2);  // unit
    const Eigen::Vector3d p_axis = v.p_bottom + axis * (v.p_tcp - v.p_bottom).dot(axis);
    const Eigen::Vector3d p_ref = v.depth > 0.004 ? p_axis : v.p_bottom;
    Eigen::Vector3d target = v.p_tcp + (v.p_hole - p_ref);
    target.z() = v.p_tcp.z() - 0.004;
    return ActionTowards(v.robot, target, v.robot.yaw() + v.yaw_error + wiggle, 1.0);
  }

  // Out to 1 cm above the hole, re-aligning.
  Eigen::VectorXf BackOff(const View& v) {
    const Eigen::Vector3d above = v.p_hole + Eigen::Vector3d(0, 0, 0.01);
    if (v.p_bottom.z() > above.z() - 0.002 || phase_steps_ > 6) Next(Phase::kAlign);
    return ActionTowards(v.robot, v.TcpForBottom(above), v.robot.yaw() + v.yaw_error, 1.0);
  }

  // Open in place.
  Eigen::VectorXf Release(const View& v) {
    if (phase_steps_ > 2) Next(Phase::kRetreat);
    return ActionTowards(v.robot, v.p_tcp, v.robot.yaw(), -1.0, 0.0);
  }

  // Up to 15 cm above the hole, open.
  Eigen::VectorXf Retreat(const View& v) const {
    return ActionTowards(v.robot, Eigen::Vector3d(v.p_tcp.x(), v.p_tcp.y(), v.p_hole.z() + 0.15),
                         v.robot.yaw(), -1.0, 0.5);
  }

  void Next(Phase p) {
    phase_ = p;
    phase_steps_ = 0;
    stalled_steps_ = 0;
  }
  Eigen::Vector3d GraspPoint(const Eigen::Isometry3d& X_WP) const {
    return X_WP * Eigen::Vector3d(0, 0, 0.5 * task_->peg_height() - kGraspBelowTopM);
  }
  // The finger axis nearest the current yaw (of the four a square peg offers; the fingers close along the
  // TCP's y axis). The fingertips stay 25 mm below the peg's top, above the block at any depth, so the axis
  // does not depend on where the block is: choosing it by the block's direction made the grasp yaw jump
  // by a quarter turn across that direction, which MSE-trained policies average
  // (docs/peg_insertion_findings.md).
  static double GraspYaw(double peg_yaw, double current_yaw) {
    return NearestSymmetricYaw(peg_yaw, kQuarterTurn, current_yaw);
  }

  const PegInsertion* task_;
  Rng rng_{0};
  Phase phase_ = Phase::kApproach;
  int phase_steps_ = 0;
  int stalled_steps_ = 0;
  int retries_ = 0;
  double grasp_yaw_ = 0.0;
  bool grasp_yaw_set_ = false;
  double last_depth_ = 0.0;
  double wiggle_ = 0.0;
};

}  // namespace

PegInsertion::PegInsertion(const TaskConfig& config) : Task(config) {
  const ObjectConfig& peg = object("peg");
  const ObjectConfig& hole = object("hole");
  for (const ObjectConfig* o : {&peg, &hole}) {
    if (o->geometry.shape != "box") {
      throw ConfigError(Where(o->geometry.where, config),
                        "peg_insertion: object '" + o->name + "' must have shape 'box', found '" +
                            o->geometry.shape + "' (the hole is a box block the class cuts the hole from)");
    }
  }
  const double widest = range("peg_width_m").high[0];
  const double side = widest + success_param("clearance_m");
  const double outer = std::min(hole.geometry.size_m[0], hole.geometry.size_m[1]);
  if (outer - side < 2 * kMinWallM) {
    throw ConfigError(Where(hole.geometry.where, config),
                      "peg_insertion: the hole block (" + std::to_string(outer) +
                          " m across) is too small for a " + std::to_string(side) +
                          " m hole (widest peg_width_m plus clearance_m) with 5 mm walls");
  }
  const double opening = 2 * config.robot.finger_travel_m;
  if (widest > opening - kFingerSpareM) {
    throw ConfigError(Where(range("peg_width_m").where, config),
                      "peg_insertion: peg_width_m up to " + std::to_string(widest) +
                          " m does not fit between the open fingers (" + std::to_string(opening) +
                          " m, 2 * robot.finger_travel_m) with 1 cm to spare");
  }
}

TaskSpec PegInsertion::Spec() {
  TaskSpec spec;
  spec.randomization = {
      {"peg_width_m", {0.022}, {0.03}, "side of the peg's square cross-section, metres"},
      {"peg_height_m", {0.08}, {0.1}, "length of the peg, metres"},
      {"peg_xy_m", {-0.15, -0.15}, {0.15, 0.15}, "x, y of the peg's centre, metres"},
      {"peg_yaw_rad", {-M_PI}, {M_PI}, "peg yaw, radians"},
      {"hole_xy_m", {-0.1, -0.1}, {0.1, 0.1}, "x, y of the hole block's centre, metres"},
      {"hole_yaw_rad", {-M_PI}, {M_PI}, "hole block yaw, radians"},
  };
  spec.success = {
      {"insertion_depth_m", 0.025, 0.002, 0.5,
       "the peg's bottom at least this far below the hole's top, metres"},
      {"clearance_m", 0.004, 0.0005, 0.02, "hole side minus peg width (total, both sides together), metres"},
      {"max_tilt_rad", 0.2, 0.01, 1.0, "the peg's axis within this angle of vertical, radians"},
  };
  spec.metrics = {"insertion_depth_m", "xy_misalignment_m"};
  spec.objects = {"table", "peg", "hole"};
  return spec;
}

ShapeConfig PegInsertion::HoleBlockShape(const std::array<double, 3>& outer_m, double side) {
  const double lx = outer_m[0], ly = outer_m[1], h = outer_m[2];
  const double wall_x = 0.5 * (lx - side);  // thickness of the walls at +-x
  const double wall_y = 0.5 * (ly - side);
  ShapeConfig shape;
  shape.shape = "compound";
  for (double s : {1.0, -1.0}) {
    ShapePart x_wall;
    x_wall.size_m = {wall_x, ly, h};
    x_wall.position_m = {s * 0.5 * (side + wall_x), 0.0, 0.0};
    shape.parts.push_back(x_wall);
  }
  for (double s : {1.0, -1.0}) {
    ShapePart y_wall;
    y_wall.size_m = {side, wall_y, h};
    y_wall.position_m = {0.0, s * 0.5 * (side + wall_y), 0.0};
    shape.parts.push_back(y_wall);
  }
  return shape;
}

void PegInsertion::BuildScene(Scene* scene, Rng* rng) {
  const ObjectConfig& peg_config = object("peg");
  const ObjectConfig& hole_config = object("hole");
  peg_width_ = Sample("peg_width_m", rng)[0];
  peg_height_ = Sample("peg_height_m", rng)[0];
  hole_side_ = peg_width_ + success_param("clearance_m");
  hole_depth_ = hole_config.geometry.size_m[2];
  const std::vector<double> hole_xy = Sample("hole_xy_m", rng);
  const double hole_yaw = Sample("hole_yaw_rad", rng)[0];
  const double separation =
      std::hypot(0.5 * hole_config.geometry.size_m[0], 0.5 * hole_config.geometry.size_m[1]) +
      std::sqrt(0.5) * peg_width_ + kSeparationMarginM;
  std::vector<double> peg_xy;
  bool placed = false;
  for (int i = 0; i < kPlacementTries && !placed; ++i) {
    peg_xy = Sample("peg_xy_m", rng);
    placed = std::hypot(peg_xy[0] - hole_xy[0], peg_xy[1] - hole_xy[1]) >= separation;
  }
  if (!placed) {
    throw ConfigError(Where(range("peg_xy_m").where, config()),
                      "randomization ranges peg_xy_m and hole_xy_m leave no room to place the peg " +
                          std::to_string(separation) + " m from the hole block's centre (tried " +
                          std::to_string(kPlacementTries) + " positions)");
  }
  const double peg_yaw = Sample("peg_yaw_rad", rng)[0];

  ObjectConfig peg = peg_config;
  peg.geometry.size_m = {peg_width_, peg_width_, peg_height_};
  ObjectConfig hole = hole_config;
  hole.geometry = HoleBlockShape(hole_config.geometry.size_m, hole_side_);
  hole.geometry.where = hole_config.geometry.where;
  for (const ObjectConfig& o : config().objects) {
    if (o.name == "peg") {
      scene->AddObject(peg, PlanarPose(peg_xy[0], peg_xy[1], 0.5 * peg_height_, peg_yaw));
    } else if (o.name == "hole") {
      scene->AddObject(hole, PlanarPose(hole_xy[0], hole_xy[1], 0.5 * hole_depth_, hole_yaw));
    } else {
      scene->AddObject(o);
    }
  }
  for (const ObjectConfig& o : config().objects) {
    if (o.joint) scene->AddJoint(o);
  }
}

Eigen::Isometry3d PegInsertion::X_WH(const Scene& scene) const {
  return scene.X_WO("hole") * Eigen::Translation3d(0, 0, 0.5 * hole_depth_);
}

Eigen::Vector3d PegInsertion::PegBottom(const Scene& scene) const {
  return scene.X_WO("peg") * Eigen::Vector3d(0, 0, -0.5 * peg_height_);
}

double PegInsertion::InsertionDepth(const Scene& scene) const {
  const Eigen::Vector3d p_HB = X_WH(scene).inverse() * PegBottom(scene);
  const bool inside = std::abs(p_HB.x()) <= 0.5 * hole_side_ && std::abs(p_HB.y()) <= 0.5 * hole_side_;
  return inside ? -p_HB.z() : std::min(-p_HB.z(), 0.0);
}

double PegInsertion::XyMisalignment(const Scene& scene) const {
  return (PegBottom(scene) - X_WH(scene).translation()).head<2>().norm();
}

double PegInsertion::PegTilt(const Scene& scene) const {
  return std::acos(std::clamp(scene.X_WO("peg").linear()(2, 2), -1.0, 1.0));
}

bool PegInsertion::Success(const Scene& scene) const {
  return InsertionDepth(scene) >= success_param("insertion_depth_m") &&
         PegTilt(scene) <= success_param("max_tilt_rad");
}

double PegInsertion::DenseReward(const Scene& scene) const {
  if (Success(scene)) return 1.0;
  const Eigen::Vector3d p_peg = scene.X_WO("peg").translation();
  const double reach = ReachReward((p_peg - scene.robot().X_WG().translation()).norm());
  const double grasp = Grasped(scene, "peg") ? 1.0 : 0.0;
  const double above = std::max(PegBottom(scene).z() - X_WH(scene).translation().z(), 0.0);
  const double align = ReachReward(std::hypot(XyMisalignment(scene), above), 10.0);
  const double insert = std::clamp(InsertionDepth(scene) / success_param("insertion_depth_m"), 0.0, 1.0);
  return 0.2 * reach + 0.2 * grasp + 0.3 * grasp * align + 0.3 * insert;
}

std::map<std::string, double> PegInsertion::Metrics(const Scene& scene) const {
  return {{"insertion_depth_m", InsertionDepth(scene)}, {"xy_misalignment_m", XyMisalignment(scene)}};
}

Eigen::Matrix<float, PegInsertion::kYawFeatureDim, 1> PegInsertion::YawFeatures(double peg_yaw, double hole_yaw,
                                                                                  double gripper_yaw) {
  Eigen::Matrix<float, kYawFeatureDim, 1> f;
  f << static_cast<float>(std::sin(4 * peg_yaw)), static_cast<float>(std::cos(4 * peg_yaw)),
      static_cast<float>(std::sin(4 * hole_yaw)), static_cast<float>(std::cos(4 * hole_yaw)),
      static_cast<float>(FoldQuarterTurn(peg_yaw - gripper_yaw)),
      static_cast<float>(FoldQuarterTurn(hole_yaw - peg_yaw));
  return f;
}

double PegInsertion::FoldQuarterTurn(double angle) { return NearestSymmetricYaw(angle, kQuarterTurn, 0.0); }

Eigen::VectorXf PegInsertion::PrivilegedState(const Scene& scene) const {
  const Eigen::Isometry3d X_WP = scene.X_WO("peg");
  const Eigen::Isometry3d X_WHole = X_WH(scene);
  const Eigen::Vector3d p_GP = X_WP.translation() - scene.robot().X_WG().translation();
  const Eigen::Vector3d p_BH = X_WHole.translation() - PegBottom(scene);
  Eigen::VectorXf s(kStateDim);
  s << X_WP.translation().cast<float>(), Quaternion(X_WP), X_WHole.translation().cast<float>(),
      Quaternion(X_WHole), static_cast<float>(peg_width_), static_cast<float>(peg_height_),
      static_cast<float>(hole_side_), p_GP.cast<float>(), p_BH.cast<float>(),
      YawFeatures(YawOf(X_WP), YawOf(X_WHole), scene.robot().yaw());
  return s;
}

std::unique_ptr<Expert> PegInsertion::MakeExpert() const {
  return std::make_unique<PegInsertionExpert>(this);
}

}  // namespace difftop
