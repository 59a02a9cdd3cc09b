// The online loop with TD-MPC on a toy environment: deterministic for a seed, a stopped run resumed gives
// the uninterrupted run's weights and log, checkpoints hold everything, and a short run learns.
#include "rl/online_loop.h"

#include <gtest/gtest.h>

#include <fstream>

#include "core/json_io.h"
#include "core/parallel.h"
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

TEST(OnlineLoop, AStoppedRunResumedEqualsTheUninterruptedRun) {
  testing::ScratchDir full, split;
  RlConfig config = TinyConfig();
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

TEST(OnlineLoop, TdmpcLearnsToReachAPoint) {
  // A tiny end-to-end run: after 600 steps the agent gets much closer to the targets than random
  // actions (return per 10-step episode: random ~2.5, reaching ~7).
  RlConfig config = TinyConfig();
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

}  // namespace
}  // namespace difftop
