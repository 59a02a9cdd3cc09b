#include "tasks/reacher_easy.h"

#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>

#include <algorithm>
#include <cmath>

#include "core/errors.h"
#include "tasks/articulation.h"
#include "tasks/common.h"
#include "tasks/control_rewards.h"

namespace difftop {
namespace {

constexpr double kJointDamping = 0.01;  // N m s / rad (DMC's)
constexpr double kShoulderHeightM = 0.01;

class ReacherExpert : public Expert {
 public:
  explicit ReacherExpert(const ReacherEasy* task) : task_(task) {}
  void Reset(Rng* /*rng*/) override {}
  Eigen::VectorXf Act(const Scene& scene) override {
    const Eigen::Vector2d goal = task_->TargetCentre(scene).head<2>();
    const double l1 = task_->upper_length(), l2 = task_->lower_length();
    const double q1 = task_->joint_position(0), q2 = task_->joint_position(1);
    // Inverse kinematics: the elbow angle from the law of cosines, on the side the wrist is bent to.
    const double c2 = std::clamp((goal.squaredNorm() - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0, 1.0);
    const double limit = ReacherEasy::kWristLimitRad - 0.05;
    const double wrist = std::clamp((q2 >= 0.0 ? 1.0 : -1.0) * std::acos(c2), -limit, limit);
    const double shoulder =
        std::atan2(goal.y(), goal.x()) - std::atan2(l2 * std::sin(wrist), l1 + l2 * std::cos(wrist));
    const double e1 = WrapAngle(shoulder - q1), e2 = wrist - q2;
    Eigen::VectorXf a(2);
    a[0] = static_cast<float>(std::clamp(kP * e1 - kD * task_->joint_velocity(0), -1.0, 1.0));
    a[1] = static_cast<float>(std::clamp(kP * e2 - kD * task_->joint_velocity(1), -1.0, 1.0));
    return a;
  }

 private:
  static constexpr double kP = 4.0;   // action per radian
  static constexpr double kD = 0.4;   // action per rad/s
  const ReacherEasy* task_;
};

}  // namespace

ReacherEasy::ReacherEasy(const TaskConfig& config) : Task(config) {
  const RobotConfig& rc = config.robot;
  if (rc.kind != "none" || rc.actions != std::vector<std::string>{"shoulder", "wrist"}) {
    throw ConfigError(rc.where, "task class reacher_easy actuates its own arm: it needs robot: {kind: none, "
                                "actions: [shoulder, wrist]}");
  }
  auto check = [&](const char* name, const char* shape, bool dynamic) {
    const ObjectConfig* o = config.FindObject(name);
    if (o == nullptr) return;  // the loader reports missing objects
    if (o->geometry.shape != shape || (o->mass_kg > 0.0) != dynamic) {
      throw ConfigError(o->geometry.where, std::string("reacher_easy: object '") + name + "' must be a " +
                                               (dynamic ? "dynamic " : "static ") + shape + " (mass_kg " +
                                               (dynamic ? "> 0" : "0") + ")");
    }
  };
  check("arm", "capsule", true);
  check("hand", "capsule", true);
  check("finger", "sphere", true);
  check("target", "sphere", false);
}

TaskSpec ReacherEasy::Spec() {
  TaskSpec spec;
  spec.randomization = {
      {"shoulder_rad", {-M_PI}, {M_PI}, "initial shoulder angle, radians"},
      {"wrist_rad", {-kWristLimitRad}, {kWristLimitRad}, "initial wrist angle, radians (within +-160 degrees)"},
      {"target_angle_rad", {0.0}, {2.0 * M_PI}, "direction of the target from the shoulder, radians"},
      {"target_radius_m", {0.05}, {0.2}, "distance of the target from the shoulder, metres"},
  };
  spec.metrics = {"distance_m"};
  spec.objects = {"arm", "hand", "finger", "target"};
  return spec;
}

double ReacherEasy::radii() const { return object("target").geometry.radius_m + object("finger").geometry.radius_m; }

void ReacherEasy::BuildScene(Scene* scene, Rng* rng) {
  const ObjectConfig& arm = object("arm");
  const ObjectConfig& hand = object("hand");
  const ObjectConfig& finger = object("finger");
  const double shoulder = Sample("shoulder_rad", rng)[0], wrist = Sample("wrist_rad", rng)[0];
  const double angle = Sample("target_angle_rad", rng)[0], radius = Sample("target_radius_m", rng)[0];
  for (const ObjectConfig& o : config().objects) {
    if (o.name == "target") {
      scene->AddObject(o, PlanarPose(radius * std::sin(angle), radius * std::cos(angle), kShoulderHeightM, 0.0));
    } else if (o.name != "arm" && o.name != "hand" && o.name != "finger") {
      scene->AddObject(o);
    }
  }
  // Link frames at the centres of mass: the arm's at half its length; the hand's where the hand capsule
  // and the fingertip sphere balance.
  const double l1 = upper_length(), l2 = lower_length(), hand_len = hand.geometry.height_m;
  const double hand_mass = hand.mass_kg + finger.mass_kg;
  const double hand_com = (hand.mass_kg * 0.5 * hand_len + finger.mass_kg * l2) / hand_mass;
  const btVector3 arm_inertia = ObjectInertia(arm), hand_inertia = ObjectInertia(hand);
  // Both capsules lie along their link's x: their inertia about the vertical hinge is the transverse one.
  const double hand_izz = hand_inertia.x() + hand.mass_kg * std::pow(0.5 * hand_len - hand_com, 2) +
                          finger.mass_kg * std::pow(l2 - hand_com, 2);
  auto mb = std::make_unique<btMultiBody>(2, 0.0, btVector3(0, 0, 0), /*fixedBase=*/true, /*canSleep=*/false);
  mb->setBaseWorldTransform(btTransform(btQuaternion::getIdentity(), btVector3(0, 0, kShoulderHeightM)));
  mb->setupRevolute(0, arm.mass_kg, btVector3(arm_inertia.z(), arm_inertia.x(), arm_inertia.x()), -1,
                    btQuaternion::getIdentity(), btVector3(0, 0, 1), btVector3(0, 0, 0), btVector3(0.5 * l1, 0, 0),
                    /*disableParentCollision=*/true);
  mb->setupRevolute(1, hand_mass, btVector3(hand_inertia.z(), hand_izz, hand_izz), 0, btQuaternion::getIdentity(),
                    btVector3(0, 0, 1), btVector3(0.5 * l1, 0, 0), btVector3(hand_com, 0, 0),
                    /*disableParentCollision=*/true);
  mb->finalizeMultiDof();
  mb->setHasSelfCollision(false);
  mb->setLinearDamping(0.0);
  mb->setAngularDamping(0.0);
  mb->setJointPos(0, shoulder);
  mb->setJointPos(1, wrist);
  // The capsules are along z in their own frames: turn them onto the link's x.
  const Eigen::Isometry3d along_x(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()));
  body_ = AddArticulation(&scene->world(), std::move(mb),
                          {{0, &arm, along_x},
                           {1, &hand, Eigen::Translation3d(0.5 * hand_len - hand_com, 0, 0) * along_x},
                           {1, &finger, Eigen::Isometry3d(Eigen::Translation3d(l2 - hand_com, 0, 0))}});
  scene->world().AddMultiBodyConstraint(
      std::make_unique<btMultiBodyJointLimitConstraint>(body_, 1, -kWristLimitRad, kWristLimitRad));
  torque_.setZero();
}

void ReacherEasy::ApplyAction(Scene* /*scene*/, const Eigen::VectorXf& action) {
  torque_ = Eigen::Vector2d(kTorqueNm * ClipAction(action[0]), kTorqueNm * ClipAction(action[1]));
}

void ReacherEasy::ApplySubstep(Scene* /*scene*/, int /*s*/, int /*n*/) {
  for (int j = 0; j < 2; ++j) ApplyJointEffort(body_, j, torque_[j], kJointDamping);
}

double ReacherEasy::joint_position(int j) const { return body_->getJointPos(j); }
double ReacherEasy::joint_velocity(int j) const { return body_->getJointVel(j); }

Eigen::Vector3d ReacherEasy::Fingertip(const Scene& /*scene*/) const {
  const double q1 = joint_position(0), q12 = q1 + joint_position(1);
  const double l1 = upper_length(), l2 = lower_length();
  return Eigen::Vector3d(l1 * std::cos(q1) + l2 * std::cos(q12), l1 * std::sin(q1) + l2 * std::sin(q12),
                         kShoulderHeightM);
}

Eigen::Vector3d ReacherEasy::TargetCentre(const Scene& scene) const { return scene.X_WO("target").translation(); }

bool ReacherEasy::Success(const Scene& scene) const {
  return Tolerance((TargetCentre(scene) - Fingertip(scene)).norm(), 0.0, radii(), 0.0, Sigmoid::kGaussian, 0.1) >= 1.0;
}

std::map<std::string, double> ReacherEasy::Metrics(const Scene& scene) const {
  return {{"distance_m", (TargetCentre(scene) - Fingertip(scene)).norm()}};
}

Eigen::VectorXf ReacherEasy::PrivilegedState(const Scene& scene) const {
  const Eigen::Vector3d to_target = TargetCentre(scene) - Fingertip(scene);
  Eigen::VectorXf s(6);
  s << static_cast<float>(joint_position(0)), static_cast<float>(joint_position(1)), static_cast<float>(to_target.x()),
      static_cast<float>(to_target.y()), static_cast<float>(joint_velocity(0)), static_cast<float>(joint_velocity(1));
  return s;
}

std::unique_ptr<Expert> ReacherEasy::MakeExpert() const { return std::make_unique<ReacherExpert>(this); }

}  // namespace difftop
