#include "tasks/reach.h"

#include <cmath>

#include "tasks/common.h"

namespace difftop {
namespace {

class ReachExpert : public Expert {
 public:
  explicit ReachExpert(const Reach* task) : task_(task) {}
  void Reset(Rng* /*rng*/) override {}
  Eigen::VectorXf Act(const Scene& scene) override {
    const Robot& robot = scene.robot();
    return ActionTowards(robot, task_->target(), robot.yaw(), robot.config().home_gripper);
  }

 private:
  const Reach* task_;
};

}  // namespace

TaskSpec Reach::Spec() {
  TaskSpec spec;
  spec.randomization = {
      {"target_xyz_m", {-0.15, -0.15, 0.05}, {0.15, 0.15, 0.3}, "x, y, z of the target point, metres"},
  };
  spec.success = {
      {"distance_m", 0.02, 0.002, 0.2, "success radius around the target, metres"},
      {"reward_scale_per_m", 5.0, 0.1, 100.0, "reward = 1 - tanh(reward_scale_per_m * distance), 1 / metres"},
  };
  spec.metrics = {"distance_m"};
  spec.objects = {"table", "target"};
  return spec;
}

void Reach::BuildScene(Scene* scene, Rng* rng) {
  const std::vector<double> xyz = Sample("target_xyz_m", rng);
  target_ = Eigen::Vector3d(xyz[0], xyz[1], xyz[2]);
  AddObjects(config(), {{"target", PlanarPose(xyz[0], xyz[1], xyz[2], 0.0)}}, scene);
}

double Reach::Distance(const Scene& scene) const {
  return (target_ - scene.robot().X_WG().translation()).norm();
}

bool Reach::Success(const Scene& scene) const { return Distance(scene) < success_param("distance_m"); }

std::map<std::string, double> Reach::Metrics(const Scene& scene) const {
  return {{"distance_m", Distance(scene)}};
}

double Reach::DenseReward(const Scene& scene) const {
  return 1.0 - std::tanh(success_param("reward_scale_per_m") * Distance(scene));
}

Eigen::VectorXf Reach::PrivilegedState(const Scene& scene) const {
  const Eigen::Vector3d rel = target_ - scene.robot().X_WG().translation();
  Eigen::VectorXf s(6);
  s << target_.cast<float>(), rel.cast<float>();
  return s;
}

std::unique_ptr<Expert> Reach::MakeExpert() const { return std::make_unique<ReachExpert>(this); }

}  // namespace difftop
