#include "tasks/cartpole_swingup.h"

#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "core/errors.h"
#include "tasks/articulation.h"
#include "tasks/common.h"
#include "tasks/control_rewards.h"

namespace difftop {
namespace {

constexpr double kSlideDamping = 5e-4;   // N s / m (DMC's slider damping)
constexpr double kHingeDamping = 2e-6;   // N m s / rad (DMC's hinge damping)
constexpr double kBalanceAngleRad = 0.4;  // the expert balances (LQR) inside this angle from upright

// The pole's parameters the expert's model needs, read from the episode's multibody.
struct CartpoleModel {
  double cart_mass, pole_mass, com_m, pivot_inertia, gravity;
};

CartpoleModel ModelOf(const btMultiBody& body, double gravity) {
  CartpoleModel m;
  m.cart_mass = body.getLinkMass(0);
  m.pole_mass = body.getLinkMass(1);
  m.com_m = body.getLink(1).m_dVector.length();  // hinge to the pole's centre of mass
  m.pivot_inertia = body.getLinkInertia(1).y() + m.pole_mass * m.com_m * m.com_m;
  m.gravity = gravity;
  return m;
}

// LQR gains K (force = -K s, s = [x, theta, x_dot, theta_dot]) for the model linearized upright,
// discretized over one control period (second-order hold of the matrix exponential), from the discrete
// Riccati equation iterated to convergence.
Eigen::Vector4d LqrGains(const CartpoleModel& m, double dt) {
  const double total = m.cart_mass + m.pole_mass, ml = m.pole_mass * m.com_m;
  const double det = total * m.pivot_inertia - ml * ml;
  Eigen::Matrix4d A = Eigen::Matrix4d::Zero();
  A(0, 2) = A(1, 3) = 1.0;
  A(2, 1) = -ml * ml * m.gravity / det;
  A(3, 1) = total * ml * m.gravity / det;
  const Eigen::Vector4d B(0, 0, m.pivot_inertia / det, -ml / det);
  const Eigen::Matrix4d Ad = Eigen::Matrix4d::Identity() + dt * A + 0.5 * dt * dt * A * A;
  const Eigen::Vector4d Bd = dt * B + 0.5 * dt * dt * A * B;
  const Eigen::Matrix4d Q = Eigen::Vector4d(1.0, 10.0, 0.1, 0.1).asDiagonal();
  const double R = 0.1;
  Eigen::Matrix4d P = Q;
  Eigen::Vector4d K = Eigen::Vector4d::Zero();
  for (int it = 0; it < 100000; ++it) {
    const double s = R + Bd.dot(P * Bd);
    K = (Ad.transpose() * P * Bd) / s;  // (B'PA)' / s
    Eigen::Matrix4d next = Q + Ad.transpose() * P * Ad - s * K * K.transpose();
    next = 0.5 * (next + next.transpose()).eval();
    const double change = (next - P).cwiseAbs().maxCoeff();
    P = next;
    if (change <= 1e-10 * P.cwiseAbs().maxCoeff()) break;
  }
  return K;
}

class CartpoleExpert : public Expert {
 public:
  explicit CartpoleExpert(const CartpoleSwingup* task) : task_(task) {}
  void Reset(Rng* /*rng*/) override { gains_ready_ = false; }
  Eigen::VectorXf Act(const Scene& scene) override {
    const CartpoleModel m = ModelOf(*task_->body(), scene.config().physics.gravity_mps2);
    if (!gains_ready_) {
      K_ = LqrGains(m, 1.0 / scene.config().control_hz);
      gains_ready_ = true;
    }
    const double x = task_->cart_position(), x_dot = task_->cart_velocity();
    const double theta = WrapAngle(task_->pole_angle()), theta_dot = task_->pole_velocity();
    double force = 0.0;
    if (std::cos(theta) > std::cos(kBalanceAngleRad)) {
      force = -K_.dot(Eigen::Vector4d(x, theta, x_dot, theta_dot));
    } else {
      // The pole's energy relative to upright at rest; pumping it to 0 with the cart's acceleration.
      const double energy = 0.5 * m.pivot_inertia * theta_dot * theta_dot +
                            m.pole_mass * m.gravity * m.com_m * (std::cos(theta) - 1.0);
      const double accel =
          kEnergyGain * energy * theta_dot * std::cos(theta) - kCentreGain * x - kCentreDamping * x_dot;
      force = (m.cart_mass + m.pole_mass) * accel;
    }
    Eigen::VectorXf a(1);
    a[0] = static_cast<float>(std::clamp(force / CartpoleSwingup::kForceN, -1.0, 1.0));
    return a;
  }

 private:
  static constexpr double kEnergyGain = 10.0;    // 1 / (J s) per m/s^2
  static constexpr double kCentreGain = 4.0;     // 1 / s^2
  static constexpr double kCentreDamping = 3.0;  // 1 / s
  const CartpoleSwingup* task_;
  Eigen::Vector4d K_ = Eigen::Vector4d::Zero();
  bool gains_ready_ = false;
};

}  // namespace

CartpoleSwingup::CartpoleSwingup(const TaskConfig& config) : Task(config) {
  const RobotConfig& rc = config.robot;
  if (rc.kind != "none" || rc.actions != std::vector<std::string>{"force"}) {
    throw ConfigError(rc.where, "task class cartpole_swingup actuates its own cart: it needs robot: {kind: none, "
                                "actions: [force]}");
  }
  auto check = [&](const char* name, const char* shape, bool dynamic) {
    const ObjectConfig* o = config.FindObject(name);
    if (o == nullptr) return;  // the loader reports missing objects
    if (o->geometry.shape != shape || (o->mass_kg > 0.0) != dynamic) {
      throw ConfigError(o->geometry.where, std::string("cartpole_swingup: object '") + name + "' must be a " +
                                               (dynamic ? "dynamic " : "static ") + shape + " (mass_kg " +
                                               (dynamic ? "> 0" : "0") + ")");
    }
  };
  check("cart", "box", true);
  check("pole", "capsule", true);
  check("rail", "capsule", false);
}

TaskSpec CartpoleSwingup::Spec() {
  TaskSpec spec;
  constexpr double kNoise = 0.0173;  // uniform with DMC's standard deviation 0.01
  spec.randomization = {
      {"cart_position_m", {-kNoise}, {kNoise}, "initial cart position, metres"},
      {"pole_angle_rad", {M_PI - kNoise}, {M_PI + kNoise}, "initial pole angle from upright, radians"},
      {"velocities", {-kNoise, -kNoise}, {kNoise, kNoise}, "initial cart (m/s) and pole (rad/s) velocities"},
  };
  spec.success = {
      {"cart_range_m", 0.25, 0.01, 1.8, "largest |cart position| that counts as centred, metres"},
      {"angle_cosine", 0.995, 0.5, 1.0, "smallest cos(pole angle) that counts as upright"},
  };
  spec.metrics = {"pole_cosine", "cart_position_m"};
  spec.objects = {"rail", "cart", "pole"};
  return spec;
}

double CartpoleSwingup::travel_m() const { return 0.5 * object("rail").geometry.height_m; }

void CartpoleSwingup::BuildScene(Scene* scene, Rng* rng) {
  const ObjectConfig& cart = object("cart");
  const ObjectConfig& pole = object("pole");
  for (const ObjectConfig& o : config().objects) {
    if (o.name != "cart" && o.name != "pole") scene->AddObject(o);
  }
  const double rail_z = object("rail").position_m[2];
  const double com = 0.5 * pole.geometry.height_m;
  auto mb = std::make_unique<btMultiBody>(2, 0.0, btVector3(0, 0, 0), /*fixedBase=*/true, /*canSleep=*/false);
  mb->setBaseWorldTransform(btTransform(btQuaternion::getIdentity(), btVector3(0, 0, rail_z)));
  mb->setupPrismatic(0, cart.mass_kg, ObjectInertia(cart), -1, btQuaternion::getIdentity(), btVector3(1, 0, 0),
                     btVector3(0, 0, 0), btVector3(0, 0, 0), /*disableParentCollision=*/true);
  mb->setupRevolute(1, pole.mass_kg, ObjectInertia(pole), 0, btQuaternion::getIdentity(), btVector3(0, 1, 0),
                    btVector3(0, 0, 0), btVector3(0, 0, com), /*disableParentCollision=*/true);
  mb->finalizeMultiDof();
  mb->setHasSelfCollision(false);
  mb->setLinearDamping(0.0);
  mb->setAngularDamping(0.0);
  const std::vector<double> velocities = Sample("velocities", rng);
  mb->setJointPos(0, Sample("cart_position_m", rng)[0]);
  mb->setJointPos(1, Sample("pole_angle_rad", rng)[0]);
  mb->setJointVel(0, velocities[0]);
  mb->setJointVel(1, velocities[1]);
  body_ = AddArticulation(&scene->world(), std::move(mb), {{0, &cart, Eigen::Isometry3d::Identity()},
                                                            {1, &pole, Eigen::Isometry3d::Identity()}});
  scene->world().AddMultiBodyConstraint(
      std::make_unique<btMultiBodyJointLimitConstraint>(body_, 0, -travel_m(), travel_m()));
  control_ = 0.0;
}

void CartpoleSwingup::ApplyAction(Scene* /*scene*/, const Eigen::VectorXf& action) {
  control_ = ClipAction(action[0]);
}

void CartpoleSwingup::ApplySubstep(Scene* /*scene*/, int /*s*/, int /*n*/) {
  ApplyJointEffort(body_, 0, kForceN * control_, kSlideDamping);
  ApplyJointEffort(body_, 1, 0.0, kHingeDamping);
}

double CartpoleSwingup::cart_position() const { return body_->getJointPos(0); }
double CartpoleSwingup::pole_angle() const { return body_->getJointPos(1); }
double CartpoleSwingup::cart_velocity() const { return body_->getJointVel(0); }
double CartpoleSwingup::pole_velocity() const { return body_->getJointVel(1); }

bool CartpoleSwingup::Success(const Scene& /*scene*/) const {
  return std::abs(cart_position()) <= success_param("cart_range_m") &&
         std::cos(pole_angle()) >= success_param("angle_cosine");
}

double CartpoleSwingup::DenseReward(const Scene& /*scene*/) const {
  const double upright = 0.5 * (std::cos(pole_angle()) + 1.0);
  const double centered = 0.5 * (1.0 + Tolerance(cart_position(), 0.0, 0.0, 2.0, Sigmoid::kGaussian, 0.1));
  const double small_control = (4.0 + Tolerance(control_, 0.0, 0.0, 1.0, Sigmoid::kQuadratic, 0.0)) / 5.0;
  const double small_velocity = 0.5 * (1.0 + Tolerance(pole_velocity(), 0.0, 0.0, 5.0, Sigmoid::kGaussian, 0.1));
  return upright * centered * small_control * small_velocity;
}

std::map<std::string, double> CartpoleSwingup::Metrics(const Scene& /*scene*/) const {
  return {{"pole_cosine", std::cos(pole_angle())}, {"cart_position_m", cart_position()}};
}

Eigen::VectorXf CartpoleSwingup::PrivilegedState(const Scene& /*scene*/) const {
  Eigen::VectorXf s(5);
  s << static_cast<float>(cart_position()), static_cast<float>(std::cos(pole_angle())),
      static_cast<float>(std::sin(pole_angle())), static_cast<float>(cart_velocity()),
      static_cast<float>(pole_velocity());
  return s;
}

std::unique_ptr<Expert> CartpoleSwingup::MakeExpert() const { return std::make_unique<CartpoleExpert>(this); }

}  // namespace difftop
