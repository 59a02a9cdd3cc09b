// Evaluation during training (docs/protocol.md rule 2; learning/trainer.h, apps/evaluate.h): for every
// policy kind a run with validation_eval gives bit-identical final weights and the same loss lines as one
// without; its evaluation lines come at every k steps and at the last step, are deterministic (except
// the times), use the first validation seeds, and the last one is the final checkpoint's evaluation on
// them. Too many episodes, or seeds that reach the test range, are refused before any training.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>

#include "apps/commands.h"
#include "apps/curves.h"
#include "apps/evaluate.h"
#include "apps/policies.h"
#include "core/errors.h"
#include "core/json_io.h"
#include "core/paths.h"
#include "tasks/demos.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

template <class E, class F>
std::string ErrorOf(F f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return "";
}

// Small configs of every policy kind (horizon 4 and 2 executed actions where chunked), 6 steps.
const char kTrain[] =
    "train: {steps: 6, batch_size: 8, log_every: 2, val_every: 0, val_fraction: 0.0, optimizer: {kind: adamw, "
    "lr: 0.001, schedule: {kind: constant}}}\n";
const char kEncoder[] = "encoder: {latent_dim: 8, state: {hidden_dims: [16]}}\n";

struct KindCase {
  std::string name, kind, yaml;
  bool needs_base = false;
};

std::vector<KindCase> Cases() {
  const std::string common = std::string(kEncoder) + kTrain;
  return {
      {"bc", "bc", common + "head: {hidden_dims: [16]}\nn_obs: 2\nhorizon: 4\nn_action_steps: 2\n"},
      {"bc_rnn", "bc_rnn", common + "rnn: {hidden_dim: 16, num_layers: 1}\nseq_len: 4\n"},
      {"diffusion", "diffusion",
       common + "n_obs: 2\nhorizon: 4\nn_action_steps: 2\ndenoiser: {timestep_embed_dim: 16, mlp: "
                "{hidden_dims: [32]}}\nnoise: {num_train_timesteps: 10}\nnum_inference_steps: 4\n"},
      {"ibc", "ibc", common + "energy: {hidden_dims: [16]}\nnum_counter_examples: 8\ndfo: {samples: 64}\n"},
      {"residual", "residual", common + "head: {hidden_dims: [16], output_activation: tanh}\n", true},
      {"difftop", "difftop",
       common + "model: {horizon: 3, residual_dim: 4, dynamics: {hidden_dims: [16]}, cost: {hidden_dims: [16]}}\n"
                "n_action_steps: 2\nthreads: 1\nsolver: {max_iterations: 3}\n",
       true},
  };
}

class ValidationEvalTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("difftop_validation_eval_" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    RecordOptions rec;
    rec.episodes = 3;
    rec.progress = false;
    RecordDemos(LoadTaskConfig("lift_cube"), rec, Path("demos.h5"));
    TrainRequest base = Request("bc", Path("base"), "");
    std::ofstream(Path("base.yaml")) << Cases()[0].yaml;
    base.config_path = Path("base.yaml");
    Policies().Train("bc", base);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  static std::string Path(const std::string& name) { return (*dir_ / name).string(); }

  static TrainRequest Request(const std::string& kind, const std::string& out, const std::string& base) {
    const TaskConfig task = LoadTaskConfig("lift_cube");
    TrainRequest r;
    r.obs_mode = "state";
    r.demos_path = Path("demos.h5");
    r.out_dir = out;
    r.task_name = task.name;
    r.task_config_yaml = RecordedTaskYaml(task);
    r.progress = false;
    r.base_dir = base;
    (void)kind;
    return r;
  }
  static TrainRequest WithValidation(TrainRequest r, int64_t every, int episodes) {
    r.validation_eval.every_steps = every;
    r.validation_eval.episodes = episodes;
    EvalOptions eval;
    eval.progress = false;
    r.evaluate = ValidationEvaluator(LoadTaskConfig("lift_cube"), r.validation_eval, eval, {"test"});
    return r;
  }
  // The log's lines without the in-training evaluations.
  static std::string LossLines(const std::string& log) {
    std::string out;
    for (const Json& line : ReadJsonLines(log)) {
      if (!line.contains("validation_eval")) out += DumpJson(line) + "\n";
    }
    return out;
  }
  // The evaluation lines without their times.
  static std::string EvalLines(const std::string& log) {
    std::string out;
    for (Json line : ReadJsonLines(log)) {
      if (!line.contains("validation_eval")) continue;
      for (const char* k : {"train_s", "wall_s", "eval_s"}) {
        EXPECT_TRUE(line.contains(k)) << k;
        line.erase(k);
      }
      out += DumpJson(line) + "\n";
    }
    return out;
  }

  static fs::path* dir_;
};

fs::path* ValidationEvalTest::dir_ = nullptr;

TEST_F(ValidationEvalTest, EveryKindTrainsBitIdenticallyWithAndWithoutIt) {
  for (const KindCase& c : Cases()) {
    SCOPED_TRACE(c.name);
    std::ofstream(Path(c.name + ".yaml")) << c.yaml;
    const std::string base = c.needs_base ? Path("base") : "";
    auto run = [&](const std::string& out, bool with) {
      TrainRequest r = Request(c.kind, Path(out), base);
      r.config_path = Path(c.name + ".yaml");
      if (with) r = WithValidation(r, 4, 2);
      return Policies().Train(c.kind, r);
    };
    const TrainedPolicy off = run(c.name + "_off", false);
    const TrainedPolicy on = run(c.name + "_on", true);
    const TrainedPolicy again = run(c.name + "_again", true);
    const nn::Vector<float> a = off.policy->GetParameters(), b = on.policy->GetParameters();
    ASSERT_EQ(a.size(), b.size());
    EXPECT_EQ(std::memcmp(a.data(), b.data(), sizeof(float) * a.size()), 0) << "weights differ";
    EXPECT_EQ(LossLines(Path(c.name + "_off/train_log.jsonl")), LossLines(Path(c.name + "_on/train_log.jsonl")));
    // Steps 4 and 6 (the last), deterministic; none without validation_eval.
    ASSERT_EQ(on.summary.evaluations.size(), 2u);
    EXPECT_EQ(on.summary.evaluations[0].first, 4);
    EXPECT_EQ(on.summary.evaluations[1].first, 6);
    EXPECT_TRUE(off.summary.evaluations.empty());
    EXPECT_EQ(EvalLines(Path(c.name + "_off/train_log.jsonl")), "");
    const std::string lines = EvalLines(Path(c.name + "_on/train_log.jsonl"));
    EXPECT_EQ(lines, EvalLines(Path(c.name + "_again/train_log.jsonl")));
    EXPECT_THAT(lines, HasSubstr("\"step\":4"));
    EXPECT_THAT(lines, HasSubstr("\"episodes\":2"));
    EXPECT_THAT(lines, HasSubstr("\"lift_height_m\""));
    // The last evaluation is the final checkpoint's, on the first two validation seeds.
    const TaskConfig task = LoadTaskConfig("lift_cube");
    std::unique_ptr<Policy> loaded = Policies().Load(Path(c.name + "_on"));
    EvalOptions eval;
    eval.progress = false;
    const InTrainingEval want = InTrainingEvalOf(Evaluate(loaded.get(), task, {50000, 50001}, eval));
    const InTrainingEval& got = on.summary.evaluations.back().second;
    EXPECT_EQ(got.episodes, 2);
    EXPECT_EQ(got.success_once, want.success_once);
    EXPECT_EQ(got.metrics.at("lift_height_m"), want.metrics.at("lift_height_m"));
    // The curve reader reads it back.
    const CellCurve curve = ReadCellCurve(Path(c.name + "_on/train_log.jsonl"));
    ASSERT_EQ(curve.points.size(), 2u);
    EXPECT_EQ(curve.points[1].step, 6);
    EXPECT_EQ(curve.loss.size(), 3u);  // steps 2, 4, 6
    EXPECT_GE(curve.points[1].wall_s, curve.points[1].train_s);
  }
}

TEST_F(ValidationEvalTest, RefusesTestSeedsAndTooManyEpisodesBeforeTraining) {
  const TaskConfig task = LoadTaskConfig("lift_cube");
  ValidationEvalConfig v;
  v.every_steps = 2;
  v.episodes = task.validation.episodes + 1;
  EXPECT_THAT(ErrorOf<ConfigError>([&] { ValidationSeeds(task, v, {"where.yaml", 3, 1}); }),
              HasSubstr("where.yaml:3:1: validation_eval.episodes (51) exceeds lift_cube's validation range"));
  // A validation range moved onto the test seeds (no longer disjoint at load would be refused; here the
  // config is edited after loading, as a cell spec may be).
  TaskConfig moved = task;
  moved.validation.seed_start = task.eval.seed_start;
  v.episodes = 2;
  EXPECT_THAT(ErrorOf<ConfigError>([&] { ValidationSeeds(moved, v, {"where.yaml"}); }),
              HasSubstr("seed 100000 of an evaluation used for training or tuning is in lift_cube's eval (test) range"));
  EXPECT_EQ(ValidationSeeds(task, v, {"where.yaml"}), (std::vector<uint64_t>{50000, 50001}));
  // A request that asks for it without a callback is a programming error.
  TrainRequest r = Request("bc", Path("no_callback"), "");
  std::ofstream(Path("nc.yaml")) << Cases()[0].yaml;
  r.config_path = Path("nc.yaml");
  r.validation_eval.every_steps = 2;
  EXPECT_THROW(Policies().Train("bc", r), std::invalid_argument);
}

TEST_F(ValidationEvalTest, TrainCommandLogsItAndRecordsItInConfigYaml) {
  std::ofstream(Path("cmd.yaml")) << Cases()[0].yaml;
  const std::string out = Path("cmd");
  std::vector<std::string> args = {"difftop", "train",   "--task",  "lift_cube", "--policy", "bc",
                                   "--obs",   "state",   "--demos", Path("demos.h5"), "--out", out,
                                   "--config", Path("cmd.yaml"), "--validation-every", "3", "--validation-episodes",
                                   "2", "--quiet"};
  std::vector<char*> argv;
  for (std::string& s : args) argv.push_back(s.data());
  ASSERT_EQ(Main(static_cast<int>(argv.size()), argv.data()), 0);
  EXPECT_EQ(ReadCellCurve(out + "/train_log.jsonl").points.size(), 2u);  // steps 3 and 6
  EXPECT_THAT(ReadFile(out + "/config.yaml"), HasSubstr("validation_eval:\n  every_steps: 3\n  episodes: 2"));
  // 51 episodes: refused before training, nothing written.
  args[args.size() - 2] = "51";
  args[11] = Path("cmd_bad");
  argv.clear();
  for (std::string& s : args) argv.push_back(s.data());
  EXPECT_EQ(Main(static_cast<int>(argv.size()), argv.data()), 2);
  EXPECT_FALSE(FileExists(Path("cmd_bad") + "/checkpoint.h5"));
}

}  // namespace
}  // namespace difftop
