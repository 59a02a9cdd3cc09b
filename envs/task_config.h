#pragma once
/// The uniform task schema: every task YAML (tasks/configs/<task>.yaml) has these keys. A variant of a
/// task is another YAML file that names its base config (`base: open_drawer`) and states only what
/// differs; the loader merges it onto the base before this schema reads it (tasks/registry.h). Defaults
/// live here; `difftop config --task <name>` prints the fully resolved config. docs/adding_a_task.md
/// walks through every key.
///
/// The task class declares which randomization ranges and success parameters it reads (TaskSpec); the
/// loader (tasks/registry.h) rejects unknown ones and fills in the class's defaults, so a resolved
/// TaskConfig always holds every parameter its class uses.

#include <algorithm>
#include <array>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/limits.h"
#include "core/yaml_io.h"
#include "envs/camera.h"
#include "envs/robot.h"
#include "envs/shapes.h"
#include "envs/world.h"
#include "perception/point_cloud.h"

namespace difftop {

/// A prismatic joint that attaches an object to a parent object (e.g. a drawer to its cabinet).
struct JointConfig {
  std::string type = "prismatic";
  std::string parent;                            // name of the parent object (static or dynamic)
  std::array<double, 3> axis = {1.0, 0.0, 0.0};  // in the parent frame
  double lower_m = 0.0;                          // joint range, metres from the nominal pose
  double upper_m = 0.2;
  double friction_n = 1.0;                       // Coulomb friction force of the slide
  SourceLocation where;  // where the joint was written (the loader checks `parent` against the objects)
  template <class A>
  void Serialize(A* a) {
    a->Location(&where);
    a->Visit("type", &type, Constraint::OneOf({"prismatic"}));
    a->Visit("parent", &parent, Constraint::NonEmpty());
    a->Visit("axis", &axis, Constraint::Range(-1000000.0, 1000000.0));
    a->Visit("lower_m", &lower_m, Constraint::Range(-limits::kMaxLength, limits::kMaxLength));
    a->Visit("upper_m", &upper_m, Constraint::Range(-limits::kMaxLength, limits::kMaxLength));
    a->Visit("friction_n", &friction_n, Constraint::NonNegative());
    a->Require(lower_m < upper_m, "joint: need lower_m < upper_m");
    a->Require(Eigen::Vector3d(axis.data()).norm() > 1e-9, "joint: axis must not be zero");
  }
};

struct ObjectConfig {
  std::string name;
  ShapeConfig geometry;  // keys inline: shape, size_m, radius_m, height_m, mesh, mesh_scale, parts
  double mass_kg = 0.0;  // 0 = static
  double friction = 0.8;
  double rolling_friction = 0.0;
  double spinning_friction = 0.0;
  double restitution = 0.0;
  double linear_damping = 0.0;
  double angular_damping = 0.0;
  // false: a visual-only marker (e.g. a goal outline): rendered and segmented like any object, but it
  // takes part in no collision, contact query or ray test. Only static objects (mass_kg 0) may opt out.
  bool collision = true;
  std::array<double, 4> rgba = {0.7, 0.7, 0.7, 1.0};
  std::string texture;
  std::array<double, 3> position_m = {0.0, 0.0, 0.0};  // nominal pose; the task's randomization moves it
  std::array<double, 3> rpy_rad = {0.0, 0.0, 0.0};
  std::optional<JointConfig> joint;

  template <class A>
  void Serialize(A* a) {
    a->Visit("name", &name, Constraint::NonEmpty());
    geometry.Serialize(a);
    a->Visit("mass_kg", &mass_kg, Constraint::Range(0.0, limits::kMaxMass));
    a->Visit("friction", &friction, Constraint::Range(0.0, limits::kMaxFriction));
    a->Visit("rolling_friction", &rolling_friction, Constraint::Range(0.0, limits::kMaxFriction));
    a->Visit("spinning_friction", &spinning_friction, Constraint::Range(0.0, limits::kMaxFriction));
    a->Visit("restitution", &restitution, Constraint::Range(0.0, 1.0));
    a->Visit("linear_damping", &linear_damping, Constraint::Range(0.0, 1.0));
    a->Visit("angular_damping", &angular_damping, Constraint::Range(0.0, 1.0));
    a->Visit("collision", &collision);
    a->Visit("rgba", &rgba, Constraint::Range(0.0, 1.0));
    a->Visit("texture", &texture);
    a->Visit("position_m", &position_m, Constraint::Range(-limits::kMaxPosition, limits::kMaxPosition));
    a->Visit("rpy_rad", &rpy_rad, Constraint::Range(-limits::kMaxAngle, limits::kMaxAngle));
    a->Visit("joint", &joint);
    a->Require(collision || mass_kg == 0.0,
               "object '" + name + "': collision: false needs a static object (mass_kg: 0)");
    a->Require(collision || !joint, "object '" + name + "': collision: false cannot have a joint");
  }
  BodyProperties properties() const {
    BodyProperties p;
    p.mass_kg = mass_kg;
    p.friction = friction;
    p.rolling_friction = rolling_friction;
    p.spinning_friction = spinning_friction;
    p.restitution = restitution;
    p.linear_damping = linear_damping;
    p.angular_damping = angular_damping;
    p.collision = collision;
    return p;
  }
};

/// A box of values: each component uniform in [low[i], high[i]].
struct RangeConfig {
  std::vector<double> low;
  std::vector<double> high;
  SourceLocation where;
  template <class A>
  void Serialize(A* a) {
    a->Location(&where);
    a->Visit("low", &low, Constraint::Range(-1000000.0, 1000000.0));
    a->Visit("high", &high, Constraint::Range(-1000000.0, 1000000.0));
    bool ok = low.size() == high.size();
    for (std::size_t i = 0; ok && i < low.size(); ++i) ok = low[i] <= high[i];
    a->Require(ok, "need low and high of the same length with low <= high");
  }
};

/// Episodes of one split: indices 0..episodes-1 use seeds seed_start + index.
struct SplitConfig {
  int64_t end() const { return seed_start + episodes; }  // one past the last seed
  int episodes = 50;
  int64_t seed_start = 0;
  template <class A>
  void Serialize(A* a) {
    a->Visit("episodes", &episodes, Constraint::Range(0, limits::kMaxEpisodes));
    a->Visit("seed_start", &seed_start, Constraint::NonNegative());
  }
};

struct TaskConfig {
  std::string name;           // registered name; variants have their own
  std::string task_class;     // YAML key "class": the C++ task class (default: name)
  std::string description;
  int horizon_steps = 100;    // control steps per episode (a step budget, never wall-clock)
  // The task's own end on success: the episode ends once success has held this many consecutive control
  // steps (0: it runs its horizon unless the evaluation asks otherwise). push_t sets 1, as Diffusion
  // Policy's Push-T ends when coverage reaches the threshold.
  int end_on_success_steps = 0;
  double control_hz = 10.0;
  PhysicsConfig physics;      // keys inline: physics_hz, solver_iterations, gravity_mps2
  RobotConfig robot;
  std::vector<ObjectConfig> objects;
  std::map<std::string, RangeConfig> randomization;  // declared by the class (TaskSpec)
  std::map<std::string, double> success;             // declared by the class (TaskSpec)
  std::vector<std::string> metrics;                   // metrics to report; empty = all the class offers
  /// The per-step reward (Env::Step): "dense" (the class's staged reward in [0, 1], 1 on success;
  /// docs/rewards.md) or "sparse" (1 on success, else 0). Absent means dense; the key is written to the
  /// resolved config only when a file or --set states it, so configs that predate it resolve to the same
  /// text (and the same run fingerprints).
  std::optional<std::string> reward;
  std::vector<CameraConfig> cameras;
  std::vector<std::string> observations = {"state", "rgb", "pointcloud"};  // modes this task supports
  PointCloudConfig pointcloud;
  /// The three disjoint seed ranges of the evaluation protocol (docs/protocol.md): `demos` records the
  /// demonstrations; `validation` is the only range anything may be tuned or chosen on (learning rates,
  /// budgets, checkpoints); `eval` is the test range, the only one the tables report. The key keeps its
  /// name `eval` (the test split) so that existing configs and `difftop eval` keep their meaning.
  SplitConfig demos{100, 0};
  SplitConfig validation{50, 50000};
  SplitConfig eval{50, 100000};
  std::string source_file;  // the YAML this came from (not serialized)
  std::vector<std::string> base_files;  // the files its `base:` chain merged in, nearest first (not serialized)
  std::vector<std::string> overrides;   // the `--set task.<path>=<value>` applied to it, in order (not serialized)

  template <class A>
  void Serialize(A* a) {
    a->Visit("name", &name, Constraint::NonEmpty());
    a->Visit("class", &task_class);
    a->Visit("description", &description);
    a->Visit("horizon_steps", &horizon_steps, Constraint::Range(1, limits::kMaxHorizonSteps));
    a->Visit("end_on_success_steps", &end_on_success_steps, Constraint::Range(0, limits::kMaxHorizonSteps));
    a->Visit("control_hz", &control_hz, Constraint::Range(1.0, 1000.0));
    physics.Serialize(a);
    a->Visit("robot", &robot);
    a->Visit("objects", &objects);
    a->Visit("randomization", &randomization);
    a->Visit("success", &success);
    a->Visit("metrics", &metrics);
    a->Visit("reward", &reward, Constraint::OneOf({"dense", "sparse"}));
    a->Visit("cameras", &cameras, Constraint::NonEmpty());
    a->Visit("observations", &observations, Constraint::OneOf({"state", "rgb", "pointcloud"}));
    a->Visit("pointcloud", &pointcloud);
    a->Visit("demos", &demos);
    a->Visit("validation", &validation);
    a->Visit("eval", &eval);
    a->Require(!name.empty(), "missing key 'name' (every task config names itself: name: <task>)");
    a->Require(!cameras.empty(),
               "missing key 'cameras' (a task needs at least one camera, e.g. cameras: [{name: front, "
               "position_m: [0.45, 0, 0.4], look_at_m: [0, 0, 0.05]}])");
    // Joint parents are checked by the loader (tasks/registry.h), located at the joint.
    for (std::size_t i = 0; i < objects.size(); ++i) {
      for (std::size_t j = 0; j < i; ++j) a->Require(objects[i].name != objects[j].name, "duplicate object name '" + objects[i].name + "'");
    }
    for (std::size_t i = 0; i < cameras.size(); ++i) {
      for (std::size_t j = 0; j < i; ++j) a->Require(cameras[i].name != cameras[j].name, "duplicate camera name '" + cameras[i].name + "'");
    }
    for (const std::string& c : pointcloud.cameras) {
      bool found = false;
      for (const CameraConfig& cam : cameras) found = found || cam.name == c;
      a->Require(found, "pointcloud.cameras names '" + c + "', which is not in cameras");
    }
    const double substeps = physics.physics_hz / control_hz;
    a->Require(std::abs(substeps - std::round(substeps)) < 1e-9,
               "physics_hz must be a whole multiple of control_hz");
    a->Require(SplitOverlap().empty(), SplitOverlap());
  }
  /// "" when demos, validation and eval (test) are pairwise disjoint; else which two overlap, where, and
  /// the fix ("demos and eval seed ranges overlap: demos [0, 100) and eval [50, 100) share [50, 100); ...").
  std::string SplitOverlap() const {
    const std::pair<const char*, const SplitConfig*> splits[] = {
        {"demos", &demos}, {"validation", &validation}, {"eval", &eval}};
    for (int i = 0; i < 3; ++i) {
      for (int j = i + 1; j < 3; ++j) {
        const SplitConfig& a = *splits[i].second;
        const SplitConfig& b = *splits[j].second;
        const int64_t lo = std::max(a.seed_start, b.seed_start), hi = std::min(a.end(), b.end());
        if (lo >= hi) continue;
        auto range = [](int64_t x, int64_t y) { return "[" + std::to_string(x) + ", " + std::to_string(y) + ")"; };
        return std::string(splits[i].first) + " and " + splits[j].first + " seed ranges overlap: " +
               splits[i].first + " " + range(a.seed_start, a.end()) + " and " + splits[j].first + " " +
               range(b.seed_start, b.end()) + " share " + range(lo, hi) +
               "; the demonstration, validation and eval (test) seeds must be disjoint: move " + splits[j].first +
               ".seed_start or use fewer episodes";
      }
    }
    return "";
  }
  int substeps() const { return static_cast<int>(std::lround(physics.physics_hz / control_hz)); }
  /// The reward kind in force: `reward`, or "dense" when absent.
  const std::string& reward_kind() const {
    static const std::string kDense = "dense";
    return reward ? *reward : kDense;
  }
  const ObjectConfig* FindObject(const std::string& object_name) const {
    for (const ObjectConfig& o : objects) {
      if (o.name == object_name) return &o;
    }
    return nullptr;
  }
};

}  // namespace difftop
