#include "apps/reference_policies.h"

#include <algorithm>
#include <stdexcept>

#include "core/format.h"
#include "core/rng.h"
#include "envs/env.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

class ReferencePolicy : public Policy {
 public:
  ReferencePolicy(std::string kind, std::string obs, int action_dim)
      : kind_(std::move(kind)), obs_(std::move(obs)), action_dim_(action_dim) {}
  std::string kind() const override { return kind_; }
  std::string observation_mode() const override { return obs_; }
  int action_dim() const override { return action_dim_; }
  void Save(const std::string& /*dir*/) const override {
    throw std::logic_error("the reference policy '" + kind_ + "' has no checkpoint to save");
  }

 private:
  std::string kind_, obs_;
  int action_dim_;
};

class NoopPolicy : public ReferencePolicy {
 public:
  NoopPolicy(const TaskConfig& task, const std::string& obs)
      : ReferencePolicy("noop", obs, task.robot.action_dim()), robot_(task.robot) {}
  void Reset(uint64_t /*seed*/) override {}
  // The zero change; with absolute position actions, the TCP's own position (the zero action would
  // drive it to the workspace centre).
  Eigen::VectorXf Act(const Observation& obs) override {
    if (!robot_.absolute_positions()) return Eigen::VectorXf::Zero(action_dim());
    return robot_.HoldAction(obs.proprio.head<3>().cast<double>());
  }

 private:
  RobotConfig robot_;
};

// The scripted expert on a replica of the evaluated environment (see the header).
class ExpertPolicy : public ReferencePolicy {
 public:
  ExpertPolicy(const TaskConfig& task, const std::string& obs)
      : ReferencePolicy("expert", obs, task.robot.action_dim()), replica_(MakeTask(task), EnvOptions{}) {}
  void Reset(uint64_t seed) override {
    replica_.Reset(seed);
    expert_ = replica_.task().MakeExpert();
    rng_ = Rng(EpisodeSeed(replica_.config().name, "expert", seed));
    expert_->Reset(&rng_);
    done_ = false;
  }
  Eigen::VectorXf Act(const Observation& /*obs*/) override {
    if (!expert_) throw std::logic_error("expert policy: Act before Reset");
    if (done_) throw std::logic_error("expert policy: Act after the replica's episode ended (it diverged)");
    const Eigen::VectorXf action = expert_->Act(replica_.scene());
    done_ = replica_.Step(action).done;
    return action;
  }

 private:
  Env replica_;
  std::unique_ptr<Expert> expert_;
  Rng rng_{0};
  bool done_ = true;
};

}  // namespace

const std::vector<std::string>& ReferenceKinds() {
  static const std::vector<std::string> kinds = {"noop", "expert"};
  return kinds;
}

bool IsReferenceKind(const std::string& kind) {
  const std::vector<std::string>& k = ReferenceKinds();
  return std::find(k.begin(), k.end(), kind) != k.end();
}

std::unique_ptr<Policy> MakeReferencePolicy(const std::string& kind, const TaskConfig& task, const std::string& obs) {
  if (kind == "noop") return std::make_unique<NoopPolicy>(task, obs);
  if (kind == "expert") return std::make_unique<ExpertPolicy>(task, obs);
  throw std::invalid_argument("no reference policy '" + kind + "' (reference policies: " + Join(ReferenceKinds()) +
                              ")");
}

}  // namespace difftop
