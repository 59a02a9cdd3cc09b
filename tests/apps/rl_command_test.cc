// `difftop rl`: a tiny run on reach writes its log, checkpoint, config and plot; --resume continues it;
// bad flags are located errors.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "core/h5.h"
#include "core/json_io.h"
#include "core/paths.h"
#include "tests/apps/main_testing.h"

namespace difftop {
namespace {

class RlCommand : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("difftop_rl_command_" + std::to_string(getpid()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    std::ofstream(Path("tiny.yaml"))
        << "model: {encoder: {latent_dim: 8, state: {hidden_dims: [16], activation: elu}}, "
           "mlp_dim: 16, horizon: 3}\n"
           "planner: {iterations: 2, num_samples: 16, num_elites: 4}\n"
           "train: {batch_size: 8}\n"
           "loop: {seed_steps: 40, eval_every: 80, eval_episodes: 1, checkpoint_every: 40}\n";
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  int Rl(std::vector<std::string> more, std::string* err) {
    std::vector<std::string> args = {"rl",    "--task",    "reach",  "--config", Path("tiny.yaml"),
                                     "--out", Path("run"), "--quiet"};
    args.insert(args.end(), more.begin(), more.end());
    return testing::RunMain(args, err);
  }
  std::filesystem::path dir_;
};

TEST_F(RlCommand, TrainsWritesItsFilesAndResumes) {
  std::string err;
  ASSERT_EQ(Rl({"--steps", "80"}, &err), 0) << err;
  for (const char* f :
       {"train_log.jsonl", "checkpoint.h5", "buffer_80.h5", "config.yaml", "task.yaml", "returns.png"}) {
    EXPECT_TRUE(std::filesystem::exists(Path("run/") + f)) << f;
  }
  std::vector<Json> log = ReadJsonLines(Path("run/train_log.jsonl"));
  ASSERT_EQ(log.size(), 2u);  // reach: 40-step episodes
  EXPECT_EQ(log[1]["env_step"], 80);
  EXPECT_TRUE(log[1].contains("eval_success"));
  ASSERT_EQ(Rl({"--steps", "120", "--resume"}, &err), 0) << err;
  log = ReadJsonLines(Path("run/train_log.jsonl"));
  ASSERT_EQ(log.size(), 3u);
  EXPECT_EQ(log[2]["env_step"], 120);
  // Resuming with another config or task is an error, and leaves the run as it was.
  std::ofstream(Path("tiny.yaml")) << "planner: {iterations: 3, num_samples: 16, num_elites: 4}\n";
  EXPECT_EQ(Rl({"--steps", "160", "--resume"}, &err), 2);
  EXPECT_NE(err.find("--config: differs from the config of the run being resumed"), std::string::npos) << err;
  EXPECT_EQ(ReadJsonLines(Path("run/train_log.jsonl")).size(), 3u);
}

// With its progress bar on (no --quiet) a run whose step count ends inside an episode (the loop finishes
// the episode) completes and writes its final evaluation: the bar once threw std::length_error there.
TEST_F(RlCommand, AStepCountInsideAnEpisodeFinishesWithTheProgressBarOn) {
  std::string err;
  const std::vector<std::string> args = {"rl", "--task", "reach", "--config", Path("tiny.yaml"), "--out", Path("run"),
                                         "--steps", "50", "--final-eval-episodes", "1"};
  ASSERT_EQ(testing::RunMain(args, &err), 0) << err;
  const std::vector<Json> log = ReadJsonLines(Path("run/train_log.jsonl"));
  ASSERT_EQ(log.size(), 2u);
  EXPECT_EQ(log[1]["env_step"], 80);
  EXPECT_TRUE(std::filesystem::exists(Path("run/eval.json")));
}

TEST_F(RlCommand, DifftopRlTrainsWithThePgLossAndResumes) {
  // The tiny config has no `difftop` section: the agent's defaults, written into the resolved config.
  std::string err;
  ASSERT_EQ(Rl({"--agent", "difftop_rl", "--steps", "80"}, &err), 0) << err;
  const std::string config = ReadFile(Path("run/config.yaml"));
  EXPECT_NE(config.find("difftop:"), std::string::npos) << config;
  EXPECT_NE(config.find("pg_loss: true"), std::string::npos) << config;
  // The offsets derived from the loop's action repeat (the tiny config keeps tdmpc.yaml's 2) are recorded.
  EXPECT_NE(config.find("reward_offset: 2"), std::string::npos) << config;
  EXPECT_NE(config.find("value_offset: 200"), std::string::npos) << config;
  std::vector<Json> log = ReadJsonLines(Path("run/train_log.jsonl"));
  ASSERT_EQ(log.size(), 2u);
  EXPECT_TRUE(log[1].contains("pg_loss"));
  EXPECT_TRUE(log[1].contains("act_ms"));     // LM planning time per action
  EXPECT_TRUE(log[1].contains("update_ms"));  // model + PG update time
  ASSERT_EQ(Rl({"--agent", "difftop_rl", "--steps", "120", "--resume"}, &err), 0) << err;
  EXPECT_EQ(ReadJsonLines(Path("run/train_log.jsonl")).size(), 3u);
  // Resuming a DiffTOP-RL run as TD-MPC is an error (the checkpoint holds another agent).
  EXPECT_NE(Rl({"--agent", "tdmpc", "--steps", "160", "--resume"}, &err), 0);
}

TEST_F(RlCommand, DifftopRlAblationsAreConfigSwitches) {
  std::ofstream(Path("tiny.yaml"), std::ios::app)
      << "difftop: {planner: mppi, pg_loss: true, pg_batch_size: 4}\n";
  std::string err;
  ASSERT_EQ(Rl({"--agent", "difftop_rl", "--steps", "80"}, &err), 0) << err;
  EXPECT_NE(ReadFile(Path("run/config.yaml")).find("planner: mppi"), std::string::npos);
  EXPECT_TRUE(ReadJsonLines(Path("run/train_log.jsonl"))[1].contains("pg_loss"));
  std::ofstream(Path("bad.yaml")) << "difftop: {planner: cem}\n";
  EXPECT_EQ(testing::RunMain({"rl", "--task", "reach", "--agent", "difftop_rl", "--config", Path("bad.yaml"),
                              "--out", Path("run2"), "--steps", "10"},
                             &err),
            2);
  EXPECT_NE(
      err.find("bad.yaml:1:11: 'planner' in rl.difftop = 'cem': expected planner to be one of: lm, mppi"),
      std::string::npos)
      << err;
}

// The log without its times, and every network tensor of the checkpoint.
std::vector<std::string> LogWithoutTimes(const std::string& dir) {
  std::vector<std::string> out;
  for (Json l : ReadJsonLines(dir + "/train_log.jsonl")) {
    EraseKeys(&l, {"wall_s", "act_ms", "update_ms"});
    out.push_back(DumpJson(l));
  }
  return out;
}
std::vector<std::vector<float>> Networks(const std::string& dir) {
  const h5::File f = h5::File::Open(dir + "/checkpoint.h5");
  std::vector<std::vector<float>> out;
  for (const char* net : {"model", "pi", "target"}) {
    const h5::Group g = f.OpenGroup(std::string("networks/") + net);
    for (const std::string& d : g.ListDatasets()) out.push_back(g.Read<float>(d).data);
  }
  return out;
}

TEST_F(RlCommand, AKilledRunResumesToTheUninterruptedResult) {
  std::string err;
  const std::vector<std::string> common = {"rl",      "--task", "reach",  "--config", Path("tiny.yaml"),
                                           "--steps", "400",    "--seed", "2",        "--quiet"};
  std::vector<std::string> full = common;
  full.insert(full.end(), {"--out", Path("full")});
  ASSERT_EQ(testing::RunMain(full, &err), 0) << err;
  // The same run in a child process, killed (SIGKILL) once it has logged 5 episodes (checkpoints at 80
  // and 160 steps; the kill lands wherever the run is).
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    std::vector<std::string> args = common;
    args.insert(args.end(), {"--out", Path("killed")});
    std::vector<char*> argv = {const_cast<char*>(DIFFTOP_EXECUTABLE)};
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(DIFFTOP_EXECUTABLE, argv.data());
    ::_exit(127);
  }
  const std::string log = Path("killed/train_log.jsonl");
  for (int i = 0; i < 60000; ++i) {
    if (FileExists(log) && ReadJsonLines(log).size() >= 5) break;
    ::usleep(1000);
  }
  ::kill(pid, SIGKILL);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the run ended before it was killed (status " << status << ")";
  std::vector<std::string> resume = common;
  resume.insert(resume.end(), {"--out", Path("killed"), "--resume"});
  ASSERT_EQ(testing::RunMain(resume, &err), 0) << err;
  EXPECT_EQ(LogWithoutTimes(Path("killed")), LogWithoutTimes(Path("full")));
  EXPECT_EQ(Networks(Path("killed")), Networks(Path("full")));
  EXPECT_TRUE(FileExists(Path("killed/buffer_400.h5")));
  EXPECT_FALSE(FileExists(Path("killed/buffer_160.h5")));  // superseded buffers are removed
}

// From pixels (the image CNN encoder over the task's rendered camera), both agents end to end with a final
// test evaluation, and a rerun is bit-identical (log and every network).
TEST_F(RlCommand, BothAgentsLearnFromPixelsDeterministically) {
  for (const char* agent : {"tdmpc", "difftop_rl"}) {
    std::string err;
    for (const char* out : {"a", "b"}) {
      ASSERT_EQ(testing::RunMain({"rl", "--task", "reach", "--config", Path("tiny.yaml"), "--agent", agent, "--obs",
                                  "rgb", "--steps", "80", "--seed", "3", "--final-eval-episodes", "1", "--quiet",
                                  "--out", Path(std::string(agent) + "_" + out)},
                                 &err),
                0)
          << agent << ": " << err;
    }
    const std::string a = Path(std::string(agent) + "_a"), b = Path(std::string(agent) + "_b");
    const std::vector<Json> log = ReadJsonLines(a + "/train_log.jsonl");
    ASSERT_EQ(log.size(), 2u) << agent;
    EXPECT_GT(log[1]["updates"].get<int64_t>(), 0) << agent;
    EXPECT_TRUE(FileExists(a + "/eval.json")) << agent;
    EXPECT_EQ(LogWithoutTimes(a), LogWithoutTimes(b)) << agent;
    EXPECT_EQ(Networks(a), Networks(b)) << agent;
  }
  // The pixel model is the state model plus the CNN: more parameters than the same config from states.
  std::string err;
  ASSERT_EQ(testing::RunMain({"rl", "--task", "reach", "--config", Path("tiny.yaml"), "--obs", "state", "--steps",
                              "40", "--seed", "3", "--quiet", "--out", Path("state")},
                             &err),
            0)
      << err;
  auto count = [](const std::vector<std::vector<float>>& nets) {
    std::size_t n = 0;
    for (const auto& t : nets) n += t.size();
    return n;
  };
  EXPECT_GT(count(Networks(Path("tdmpc_a"))), count(Networks(Path("state"))) + 1000);
}

TEST_F(RlCommand, BadFlagsAreLocatedErrors) {
  std::string err;
  EXPECT_EQ(Rl({"--steps", "80", "--obs", "pointcloud"}, &err), 2);
  EXPECT_NE(err.find("--obs: expected state or rgb"), std::string::npos) << err;
  EXPECT_EQ(Rl({"--steps", "80", "--agent", "ppo"}, &err), 2);
  EXPECT_NE(err.find("--agent: unknown agent 'ppo' (available: tdmpc, difftop_rl)"), std::string::npos)
      << err;
  EXPECT_EQ(Rl({"--steps", "0"}, &err), 2);
  EXPECT_NE(err.find("--steps: 0 is out of range"), std::string::npos) << err;
  EXPECT_EQ(Rl({"--steps", "80", "--resume"}, &err), 2);
  EXPECT_NE(err.find("--resume: no checkpoint to resume from"), std::string::npos) << err;
  std::ofstream(Path("bad.yaml")) << "planner: {num_sampels: 3}\n";
  EXPECT_EQ(testing::RunMain({"rl", "--task", "reach", "--config", Path("bad.yaml"), "--out", Path("run"),
                              "--steps", "10"},
                             &err),
            2);
  EXPECT_NE(err.find("bad.yaml:1:11: unknown key 'num_sampels'"), std::string::npos) << err;
  // A `difftop` section would be ignored by TD-MPC: refused, whether from the file or a --set.
  EXPECT_EQ(Rl({"--steps", "80", "--set", "rl.difftop.pg_coef=0.5"}, &err), 2);
  EXPECT_NE(err.find("has a `difftop` section, which only --agent difftop_rl uses"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(Path("run/train_log.jsonl")));
}

}  // namespace
}  // namespace difftop
