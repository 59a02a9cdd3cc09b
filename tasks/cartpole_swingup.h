#pragma once
/// cartpole_swingup: DeepMind Control's cartpole-swingup in Bullet. A cart slides on a rail, a pole hangs
/// from it on a hinge; the pole starts pointing down and must be swung up and balanced, centred.
///
/// Model (dm_control suite/cartpole.xml): the rail along world x at height z_rail (the `rail` object's
/// z), the cart's travel +-rail.height_m / 2 (1.8 m); cart 1 kg, its hinge at the cart's centre; the pole
/// a capsule of length pole.height_m (1 m) and 0.1 kg from the hinge up, its centre of mass at half its
/// length. Viscous damping 5e-4 N s/m on the slide and 2e-6 N m s/rad on the hinge, contacts disabled.
/// Built as one fixed-base Featherstone multibody (a prismatic link, then a revolute one about world y)
/// from the config's `cart` and `pole` objects (their geometry, mass and colour; tasks/articulation.h);
/// the other objects (`rail`, `floor`) are static, visual-only scenery. Robot: kind `none`, actions
/// [force].
/// Action (1): the force on the cart, times 10 N (DMC's motor gear 10), clipped to [-1, 1].
/// Pole angle theta: the hinge's joint position, 0 upright, positive turning the pole's tip towards +x;
/// DMC's observation reads it as cos = R_zz and sin = R_xz of the pole's rotation.
/// Timing: control_hz 100 (DMC's control timestep 0.01 s), physics_hz 1000 (10 semi-implicit Euler
/// steps per control step where DMC integrates one RK4 step), horizon_steps 1000 (DMC's 10 s episode).
/// Randomization (DMC's swing-up: position 0.01 * N(0, 1), angle pi + 0.01 * N(0, 1), velocities 0.01 *
/// N(0, 1); here uniform boxes with the same standard deviation, +-0.0173): cart_position_m (1),
/// pole_angle_rad (1), velocities (2: cart m/s, pole rad/s).
/// Success (DMC's sparse reward): |x| <= success.cart_range_m (0.25) and cos(theta) >=
/// success.angle_cosine (0.995).
/// Dense reward (DMC's smooth swing-up reward, dm_control/utils/rewards.py tolerance()):
///   upright * centered * small_control * small_velocity, with upright = (cos(theta) + 1) / 2,
///   centered = (1 + tolerance(x, margin 2)) / 2, small_control = (4 + tolerance(u, margin 1,
///   value_at_margin 0, quadratic)) / 5 for the step's clipped action u, small_velocity = (1 +
///   tolerance(theta_dot, margin 5)) / 2; tolerance's default gaussian with value 0.1 at the margin.
///   In [0, 1]; 1 only when upright, centred, still and unforced. Sparse: the success indicator (DMC's
///   swingup_sparse).
/// Metrics: pole_cosine (cos(theta)), cart_position_m.
/// PrivilegedState (5, DMC's observation): cart position x, cos(theta), sin(theta), x_dot, theta_dot.
/// Expert: energy-based swing-up (cart acceleration k_E * E * theta_dot * cos(theta), E the pole's
/// energy relative to upright at rest, minus a centring term) until |theta| < 0.4 rad, then LQR balance
/// (gains from the discrete Riccati equation of the model linearized upright, with the multibody's own
/// masses and inertias).

#include "envs/task.h"

class btMultiBody;

namespace difftop {

class CartpoleSwingup : public Task {
 public:
  /// Throws ConfigError (located at the robot) unless the robot is kind none with actions [force], or
  /// (at the object) unless cart, pole and rail are dynamic box, dynamic capsule and static capsule.
  explicit CartpoleSwingup(const TaskConfig& config);
  static TaskSpec Spec();
  void BuildScene(Scene* scene, Rng* rng) override;
  bool Success(const Scene& scene) const override;
  std::map<std::string, double> Metrics(const Scene& scene) const override;
  Eigen::VectorXf PrivilegedState(const Scene& scene) const override;
  double DenseReward(const Scene& scene) const override;
  void ApplyAction(Scene* scene, const Eigen::VectorXf& action) override;
  void ApplySubstep(Scene* scene, int s, int n) override;
  std::unique_ptr<Expert> MakeExpert() const override;

  static constexpr double kForceN = 10.0;  // force at action 1 (DMC's gear)

  /// The episode's state: cart position (m), pole angle (rad), and their rates.
  double cart_position() const;
  double pole_angle() const;
  double cart_velocity() const;
  double pole_velocity() const;
  /// The last action, clipped to [-1, 1] (0 before the first step).
  double control() const { return control_; }
  /// The multibody of the current episode (links 0: cart, 1: pole).
  const btMultiBody* body() const { return body_; }
  double travel_m() const;  // half the rail's length

 private:
  btMultiBody* body_ = nullptr;
  double control_ = 0.0;
};

}  // namespace difftop
