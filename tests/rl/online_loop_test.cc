// The online loop with TD-MPC on a toy environment: deterministic for a seed, a stopped run resumed gives
// the uninterrupted run's weights and log, checkpoints hold everything, and a short run learns; all of it
// with prioritized replay too (whose updates set the sampled starts' priorities to their TD errors, and
// whose alpha 0 is today's uniform run exactly). The per config's errors are located.
#include "rl/online_loop.h"

#include <gtest/gtest.h>

#include <fstream>
#include <map>

#include "core/json_io.h"
#include "core/parallel.h"
#include "core/paths.h"
#include "rl/rl_config.h"
#include "tests/rl/rl_testing.h"

namespace difftop {
namespace {

using testing::LoopRun;
using testing::WithoutWallTime;

RlConfig TinyConfig() { return testing::TinyLoopConfig(); }

LoopRun RunLoop(const RlConfig& config, const std::string& dir, int64_t steps, uint64_t seed,
                bool resume = false) {
  return testing::RunLoop("tdmpc", config, dir, steps, seed, resume);
}

TEST(OnlineLoop, IsDeterministicForASeed) {
  testing::ScratchDir a, b, c;
  const LoopRun r1 = RunLoop(TinyConfig(), a.path(), 60, 3);
  const LoopRun r2 = RunLoop(TinyConfig(), b.path(), 60, 3);
  const LoopRun r3 = RunLoop(TinyConfig(), c.path(), 60, 4);
  EXPECT_EQ(r1.summary.env_steps, 60);
  EXPECT_EQ(r1.summary.episodes, 6);
  // Pretraining (one update per seed-step transition) then one per transition: one per step in all.
  EXPECT_EQ(r1.summary.updates, 60);
  EXPECT_EQ(r1.model().model_parameters(), r2.model().model_parameters());
  EXPECT_EQ(r1.model().pi_parameters(), r2.model().pi_parameters());
  EXPECT_EQ(WithoutWallTime(r1.log), WithoutWallTime(r2.log));
  EXPECT_NE(r1.model().model_parameters(), r3.model().model_parameters());
}

TEST(OnlineLoop, ResultsDoNotDependOnTheThreadCount) {
  testing::ScratchDir a, b;
  RlConfig config = TinyConfig();
  config.model.mlp_dim = 64;  // wide enough for the layers to split their work
  config.train.batch_size = 64;
  const int before = ComputeThreads();
  SetComputeThreads(1);
  const LoopRun one = RunLoop(config, a.path(), 40, 7);
  SetComputeThreads(2);
  const LoopRun two = RunLoop(config, b.path(), 40, 7);
  SetComputeThreads(before);
  EXPECT_EQ(one.model().model_parameters(), two.model().model_parameters());
  EXPECT_EQ(one.model().pi_parameters(), two.model().pi_parameters());
  EXPECT_EQ(WithoutWallTime(one.log), WithoutWallTime(two.log));
}

RlConfig WithPer(RlConfig config, double alpha = 0.6, double beta = 0.4) {
  config.train.per.alpha = alpha;
  config.train.per.beta = beta;
  return config;
}

class OnlineLoopResume : public ::testing::TestWithParam<bool> {};  // prioritized replay on / off

TEST_P(OnlineLoopResume, AStoppedRunResumedEqualsTheUninterruptedRun) {
  testing::ScratchDir full, split;
  RlConfig config = GetParam() ? WithPer(TinyConfig()) : TinyConfig();
  config.loop.eval_every = 30;  // the stop at 40 is no evaluation point of the uninterrupted run
  const LoopRun uninterrupted = RunLoop(config, full.path(), 80, 5);
  RunLoop(config, split.path(), 40, 5);
  const LoopRun resumed = RunLoop(config, split.path(), 80, 5, /*resume=*/true);
  EXPECT_TRUE(resumed.summary.resumed);
  EXPECT_EQ(resumed.summary.resumed_from_step, 40);
  EXPECT_EQ(resumed.summary.updates, uninterrupted.summary.updates);
  const TdmpcModel<float>& a = uninterrupted.model();
  const TdmpcModel<float>& b = resumed.model();
  EXPECT_EQ(a.model_parameters(), b.model_parameters());
  EXPECT_EQ(a.pi_parameters(), b.pi_parameters());
  EXPECT_EQ(a.target_parameters(), b.target_parameters());
  // The same log, but for the evaluation the stopped run made at its end.
  std::vector<Json> stopped_log = resumed.log;
  ASSERT_EQ(stopped_log.size(), uninterrupted.log.size());
  for (Json& l : stopped_log) {
    if (l["env_step"] == 40) {
      EraseKeys(&l, {"eval_return", "eval_success", "eval_success_once"});
    }
  }
  EXPECT_EQ(WithoutWallTime(stopped_log), WithoutWallTime(uninterrupted.log));
}

INSTANTIATE_TEST_SUITE_P(Replay, OnlineLoopResume, ::testing::Bool(),
                         [](const ::testing::TestParamInfo<bool>& i) {
                           return i.param ? "Prioritized" : "Uniform";
                         });

TEST(OnlineLoop, PerAlphaZeroIsTheUniformRunExactly) {
  testing::ScratchDir a, b, c;
  const LoopRun uniform = RunLoop(TinyConfig(), a.path(), 60, 3);
  const LoopRun alpha0 = RunLoop(WithPer(TinyConfig(), 0.0, 0.9), b.path(), 60, 3);
  const LoopRun per = RunLoop(WithPer(TinyConfig()), c.path(), 60, 3);
  EXPECT_EQ(uniform.model().model_parameters(), alpha0.model().model_parameters());
  EXPECT_EQ(uniform.model().pi_parameters(), alpha0.model().pi_parameters());
  EXPECT_EQ(WithoutWallTime(uniform.log), WithoutWallTime(alpha0.log));
  // Prioritized replay is wired in: it changes the run.
  EXPECT_NE(uniform.model().model_parameters(), per.model().model_parameters());
}

TEST(TdmpcAgent, AnUpdateSetsTheSampledStartsPrioritiesToTheirTdErrors) {
  const RlConfig config = WithPer(TinyConfig());
  testing::PointEnv env;
  TdmpcAgent agent(config.model, config.planner, config.train, "state", env.dims(), 2, 5);
  ReplayBuffer buffer(env.dims(), 2, 1000, agent.replay_sampling());
  ASSERT_TRUE(buffer.prioritized());
  for (int tag = 0; tag < 4; ++tag) buffer.Add(testing::TaggedEpisode(tag, 10));
  for (uint64_t u = 0; u < 3; ++u) {
    Rng rng(u);
    agent.Update(&buffer, 100, &rng);
  }
  // The next update's sample and TD errors, replayed on a copy of the model from the same stream.
  TdmpcModel<float> copy(agent.model());
  Rng r_agent(7), r_copy(7);
  SequenceBatch batch;
  buffer.Sample(config.train.batch_size, config.model.horizon, &r_copy, &batch);
  TdmpcModel<float>::Targets targets;
  copy.ComputeTargets(batch, &r_copy, &targets);
  const TdmpcLosses losses = copy.ModelLoss(batch, targets, &r_copy, nullptr, nullptr);
  std::map<std::pair<int, int>, double> priority;  // (episode, step): the last draw's TD error
  std::vector<std::pair<int, int>> all;
  for (int e = 0; e < 4; ++e) {
    for (int t = 0; t + 3 <= 10; ++t) all.emplace_back(e, t);
  }
  std::map<std::pair<int, int>, double> before;
  for (const auto& s : all) before[s] = buffer.Priority(s.first, s.second);
  for (int b = 0; b < batch.batch_size(); ++b) {
    priority[{static_cast<int>(batch.obs[0].proprio(0, b)), static_cast<int>(batch.obs[0].proprio(1, b))}] =
        std::min(losses.td_error(b), 1e4) + 1e-6;
  }
  agent.Update(&buffer, 100, &r_agent);
  for (const auto& s : all) {
    const auto it = priority.find(s);
    EXPECT_EQ(buffer.Priority(s.first, s.second), it != priority.end() ? it->second : before[s])
        << s.first << ", " << s.second;
  }
  EXPECT_GT(losses.td_error.minCoeff(), 0.0);
}

TEST(OnlineLoop, ResumeErrorsNameTheProblem) {
  testing::ScratchDir dir;
  EXPECT_THROW(RunLoop(TinyConfig(), dir.path(), 20, 1, /*resume=*/true), ConfigError);
  RunLoop(TinyConfig(), dir.path(), 20, 1);
  try {
    RunLoop(TinyConfig(), dir.path(), 40, 2, /*resume=*/true);
    FAIL() << "resumed with another seed";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("seed 1"), std::string::npos) << e.what();
  }
  RlConfig wider = TinyConfig();
  wider.model.mlp_dim = 17;
  EXPECT_THROW(RunLoop(wider, dir.path(), 40, 1, /*resume=*/true), DataError);
}

TEST(OnlineLoop, LogsEveryEpisodeAndEvaluates) {
  testing::ScratchDir dir;
  const LoopRun r = RunLoop(TinyConfig(), dir.path(), 40, 1);
  ASSERT_EQ(r.log.size(), 4u);
  EXPECT_EQ(r.log[0]["env_step"], 10);
  EXPECT_FALSE(r.log[0].contains("model_loss"));  // seed steps: no updates yet
  EXPECT_TRUE(r.log[1].contains("eval_return"));
  EXPECT_TRUE(r.log[1].contains("model_loss"));
  EXPECT_TRUE(r.log[1].contains("update_ms"));
  EXPECT_FALSE(r.log[1].contains("act_ms"));  // the seed steps' random actions are not planned
  EXPECT_TRUE(r.log[2].contains("act_ms"));
  EXPECT_TRUE(r.log[3].contains("eval_success"));
  EXPECT_TRUE(r.summary.final_eval_return.has_value());
}

class OnlineLoopLearns : public ::testing::TestWithParam<bool> {};  // prioritized replay on / off

TEST_P(OnlineLoopLearns, TdmpcLearnsToReachAPoint) {
  // A tiny end-to-end run: after 600 steps the agent gets much closer to the targets than random
  // actions (return per 10-step episode: random ~2.5, reaching ~7).
  RlConfig config = GetParam() ? WithPer(TinyConfig()) : TinyConfig();
  config.model.mlp_dim = 32;
  config.model.encoder.latent_dim = 16;
  config.train.batch_size = 32;
  config.planner.num_samples = 64;
  config.planner.num_elites = 8;
  config.loop.seed_steps = 100;
  config.loop.eval_every = 0;
  config.loop.eval_episodes = 10;
  config.loop.checkpoint_every = 0;
  testing::ScratchDir dir;
  const LoopRun r = RunLoop(config, dir.path(), 600, 1);
  ASSERT_TRUE(r.summary.final_eval_return.has_value());
  EXPECT_GT(*r.summary.final_eval_return, 5.0);
}

INSTANTIATE_TEST_SUITE_P(Replay, OnlineLoopLearns, ::testing::Bool(),
                         [](const ::testing::TestParamInfo<bool>& i) {
                           return i.param ? "Prioritized" : "Uniform";
                         });

TEST(RlConfig, PerRejectsBadExponentsNamingTheKey) {
  auto error = [](const std::string& yaml) {
    try {
      LoadYamlString<RlConfig>(yaml, "x.yaml", "rl");
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  for (const std::string yaml : {"train: {per: {alpha: -0.1}}\n", "train: {per: {alpha: 1.5}}\n"}) {
    const std::string e = error(yaml);
    EXPECT_NE(e.find("x.yaml"), std::string::npos) << e;
    EXPECT_NE(e.find("alpha"), std::string::npos) << e;
  }
  for (const std::string yaml : {"train: {per: {beta: -1}}\n", "train: {per: {beta: 1.01}}\n"}) {
    const std::string e = error(yaml);
    EXPECT_NE(e.find("x.yaml"), std::string::npos) << e;
    EXPECT_NE(e.find("beta"), std::string::npos) << e;
  }
  const RlConfig ok = LoadYamlString<RlConfig>("train: {per: {alpha: 0.6}}\n", "x.yaml", "rl");
  EXPECT_EQ(ok.train.per.alpha, 0.6);
  EXPECT_EQ(ok.train.per.beta, 0.4);           // the reference's
  EXPECT_EQ(RlConfig{}.train.per.alpha, 0.0);  // uniform unless asked
}

TEST(RlConfig, TdmpcPerIsTheDefaultWithTheReferencesPrioritizedReplay) {
  const std::string dir = RepoRoot() + "/rl/configs/";
  const RlConfig per = LoadYamlFile<RlConfig>(dir + "tdmpc_per.yaml", "rl");
  const RlConfig uniform = LoadYamlFile<RlConfig>(dir + "tdmpc.yaml", "rl");
  EXPECT_EQ(per.train.per.alpha, 0.6);
  EXPECT_EQ(per.train.per.beta, 0.4);
  EXPECT_EQ(uniform.train.per.alpha, 0.0);
  EXPECT_EQ(ToYaml(WithPer(uniform)), ToYaml(per));
  EXPECT_EQ(LoadYamlFile<RlConfig>(dir + "tdmpc_paper.yaml", "rl").train.per.alpha, 0.6);
}

}  // namespace
}  // namespace difftop
