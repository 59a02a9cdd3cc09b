#include "tests/rl/rl_testing.h"

#include <unistd.h>

#include <cmath>
#include <random>

namespace difftop::testing {

Observation PointEnv::Reset(uint64_t seed) {
  Rng rng(seed);
  target_ =
      Eigen::Vector2f(static_cast<float>(rng.Uniform(-0.5, 0.5)), static_cast<float>(rng.Uniform(-0.5, 0.5)));
  position_.setZero();
  t_ = 0;
  return Observe();
}

RlStep PointEnv::Step(const Eigen::VectorXf& action) {
  position_ += 0.1f * action.cwiseMax(-1.0f).cwiseMin(1.0f);
  ++t_;
  const double d = (target_ - position_).norm();
  return RlStep{Observe(), 1.0 - std::tanh(5.0 * d), t_ >= horizon_, d < 0.05};
}

ObsDims PointEnv::dims() const {
  ObsDims d;
  d.proprio_dim = 3;
  d.state_dim = 4;
  return d;
}

Observation PointEnv::Observe() const {
  Observation o;
  o.proprio = Eigen::Vector3f(position_.x(), position_.y(), static_cast<float>(t_) / horizon_);
  o.state.resize(4);
  o.state << target_, target_ - position_;
  return o;
}

RlEpisode TaggedEpisode(int tag, int length) {
  PointEnv env;
  RlEpisode e;
  e.obs.Resize(env.dims(), length + 1, 1);
  for (int k = 0; k <= length; ++k) {
    e.obs.proprio.col(k) = Eigen::Vector3f(static_cast<float>(tag), static_cast<float>(k), 0.0f);
    e.obs.state.col(k) = Eigen::Vector4f(static_cast<float>(tag + k), 0.0f, 0.0f, 0.0f);
  }
  e.actions.resize(2, length);
  e.rewards.resize(length);
  for (int k = 0; k < length; ++k) {
    e.actions.col(k) = Eigen::Vector2f(k / 100.0f, -k / 100.0f);
    e.rewards(k) = static_cast<float>(tag * 1000 + k);
  }
  return e;
}

ScratchDir::ScratchDir() {
  static int counter = 0;
  dir_ = std::filesystem::temp_directory_path() /
         ("difftop_rl_test_" + std::to_string(getpid()) + "_" + std::to_string(counter++));
  std::filesystem::remove_all(dir_);
  std::filesystem::create_directories(dir_);
}

ScratchDir::~ScratchDir() {
  std::error_code ec;
  std::filesystem::remove_all(dir_, ec);
}

SequenceBatchT<double> ToDouble(const SequenceBatch& batch) {
  SequenceBatchT<double> out;
  for (const ObsBatch& o : batch.obs) {
    ObsBatchT<double> d;
    d.batch_size = o.batch_size;
    d.n_obs = o.n_obs;
    d.proprio = o.proprio.cast<double>();
    d.state = o.state.cast<double>();
    d.rgb = o.rgb;
    out.obs.push_back(std::move(d));
  }
  for (const Eigen::MatrixXf& a : batch.actions) out.actions.push_back(a.cast<double>());
  for (const Eigen::MatrixXf& r : batch.rewards) out.rewards.push_back(r.cast<double>());
  out.starts = batch.starts;
  out.weights = batch.weights.cast<double>();
  return out;
}

RlConfig TinyLoopConfig() {
  RlConfig c;
  c.model.encoder.latent_dim = 8;
  c.model.encoder.state.hidden_dims = {16};
  c.model.encoder.state.activation = nn::Activation::kELU;
  c.model.mlp_dim = 16;
  c.model.horizon = 3;
  c.planner.iterations = 2;
  c.planner.num_samples = 24;
  c.planner.num_elites = 4;
  c.planner.mixture_coef = 0.2;
  c.train.batch_size = 8;
  c.train.std_schedule = {0.5, 0.05, 100};
  c.train.horizon_schedule = {1, 3, 100};
  c.loop.seed_steps = 20;
  c.loop.action_repeat = 1;
  c.loop.eval_every = 20;
  c.loop.eval_episodes = 2;
  c.loop.checkpoint_every = 20;
  return c;
}

const TdmpcModel<float>& LoopRun::model() const { return dynamic_cast<const TdmpcAgent&>(*agent).model(); }

LoopRun RunLoop(const std::string& kind, const RlConfig& config, const std::string& dir, int64_t steps,
                uint64_t seed, bool resume) {
  PointEnv env;
  LoopRun run;
  run.agent = MakeRlAgent(kind, config, "state", env.dims(), env.action_dim(), seed);
  LoopOptions options;
  options.total_steps = steps;
  options.seed = seed;
  options.out_dir = dir;
  options.resume = resume;
  options.train_seed = [](int64_t i) { return static_cast<uint64_t>(1000 + i); };
  options.eval_seed = [](int64_t j) { return static_cast<uint64_t>(j); };
  OnlineLoop loop(&env, run.agent.get(), config.loop, options);
  run.summary = loop.Run();
  run.log = ReadJsonLines(RlLogPath(dir));
  return run;
}

std::vector<std::string> WithoutWallTime(std::vector<Json> log) {
  std::vector<std::string> out;
  for (Json& l : log) {
    EraseKeys(&l, {"wall_s", "act_ms", "update_ms"});
    out.push_back(DumpJson(l));
  }
  return out;
}

}  // namespace difftop::testing
