// `difftop rl`: online reinforcement learning on a task (rl/): TD-MPC with MPPI planning.
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iostream>

#include "apps/commands.h"
#include "apps/rl_cell.h"
#include "core/atomic_file.h"
#include "core/errors.h"
#include "core/format.h"
#include "core/json_io.h"
#include "core/parallel.h"
#include "core/paths.h"
#include "core/progress.h"
#include "core/yaml_io.h"
#include "core/yaml_merge.h"
#include "envs/env.h"
#include "perception/plot.h"
#include "rl/rl_config.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

/// envs/'s Env as the loop's RlEnv (the rl/ module never sees Bullet).
class TaskRlEnv final : public RlEnv {
 public:
  TaskRlEnv(const TaskConfig& task, const std::string& obs_mode) : env_(MakeTask(task), Options(obs_mode)) {
    const Observation o = env_.Reset(static_cast<uint64_t>(task.eval.seed_start));
    dims_.proprio_dim = static_cast<int>(o.proprio.size());
    if (obs_mode == "state") dims_.state_dim = static_cast<int>(o.state.size());
    if (obs_mode == "rgb") {
      for (const CameraImage& image : o.images)
        dims_.cameras.push_back({image.name, image.intrinsics.height, image.intrinsics.width});
    }
  }
  Observation Reset(uint64_t seed) override {
    const auto t0 = std::chrono::steady_clock::now();
    Observation o = env_.Reset(seed);
    env_s_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return o;
  }
  RlStep Step(const Eigen::VectorXf& action) override {
    const auto t0 = std::chrono::steady_clock::now();
    ++steps_;
    StepResult r = env_.Step(action);
    env_s_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return RlStep{std::move(r.observation), r.reward, r.done, r.info.success};
  }
  int action_dim() const override { return env_.action_dim(); }
  ObsDims dims() const override { return dims_; }
  /// Environment steps taken so far and the wall time spent in Reset and Step (the final evaluation's
  /// episode lengths and its agent time per action).
  int64_t steps() const { return steps_; }
  double env_s() const { return env_s_; }

 private:
  static EnvOptions Options(const std::string& obs_mode) {
    EnvOptions o;
    o.observations = {obs_mode};
    return o;
  }
  Env env_;
  ObsDims dims_;
  int64_t steps_ = 0;
  double env_s_ = 0.0;
};

// Training episode i's seed: a hash of (task, "rl_train", i), never one of the validation or test seeds.
uint64_t TrainSeed(const TaskConfig& task, int64_t i) {
  for (uint64_t salt = 0;; ++salt) {
    const uint64_t s =
        EpisodeSeed(task.name, "rl_train" + (salt ? std::to_string(salt) : ""), static_cast<uint64_t>(i));
    auto in = [&](const SplitConfig& split) {
      return s >= static_cast<uint64_t>(split.seed_start) &&
             s < static_cast<uint64_t>(split.seed_start + split.episodes);
    };
    if (!in(task.validation) && !in(task.eval) && !in(task.demos)) return s;
  }
}

std::string Status(const Json& line) {
  std::string s = "ep " + std::to_string(line["episode"].get<int64_t>()) + " return " +
                  FormatFixed(line["return"].get<double>(), 2) + " success " +
                  std::to_string(line["success"].get<int>());
  if (line.contains("eval_return")) {
    s += " | eval return " + FormatFixed(line["eval_return"].get<double>(), 2) + " success " +
         FormatFixed(line["eval_success"].get<double>(), 2);
  }
  return s;
}

// returns.png: episode return (training) and evaluation return against environment steps.
void WriteReturnsPlot(const std::string& out_dir, const std::string& title) {
  LineSeries train{"episode return", {}, {}}, eval{"eval return (validation seeds)", {}, {}};
  for (const Json& line : ReadJsonLines(RlLogPath(out_dir))) {
    const double step = line["env_step"].get<double>();
    train.x.push_back(step);
    train.y.push_back(line["return"].get<double>());
    if (line.contains("eval_return")) {
      eval.x.push_back(step);
      eval.y.push_back(line["eval_return"].get<double>());
    }
  }
  LinePlot plot{title, "environment steps", "return", {train, eval}};
  WritePng(RenderLinePlot(plot), out_dir + "/returns.png");
}

// --config, or the agent's default config (rl/configs/<agent>.yaml), with the rl.* --set values applied
// (e.g. --set rl.loop.action_repeat=8). DiffTOP-RL without a `difftop` section takes its defaults, and
// the offsets a config leaves out are derived (ResolveRlConfig), both written into the resolved config; a
// `difftop` section for another agent is refused (it would be ignored).
RlConfig LoadRlConfig(const ParsedArgs& args, const std::vector<std::string>& sets) {
  const std::string agent = args.get("agent");
  const std::string path =
      args.has("config") ? args.get("config") : RepoRoot() + "/rl/configs/" + agent + ".yaml";
  if (!FileExists(path)) throw ConfigError({"--config"}, "no such file: " + path);
  RlConfig config = LoadYamlFileWithOverrides<RlConfig>(path, "rl", sets, "rl");
  if (!CompleteRlConfig(agent, &config)) {
    throw ConfigError({"--config"}, path + " (with the --set values) has a `difftop` section, which only --agent "
                                    "difftop_rl uses: remove it, or its rl.difftop.* --set values, for --agent " +
                                        agent);
  }
  return config;
}

// --final-eval-episodes N: the final agent on the first N seeds of the task's test split (its `eval`
// split: docs/protocol.md rule 1, the seeds a table may report), without exploration, one EvaluateAgent
// episode per seed (its streams keyed by the run's seed and the episode), written to <out>/eval.json:
// {"split": "test", "env_step", "seed_start", "episodes": [{"seed", "return", "success_at_end",
// "success_once", "length"}], "mean_return", "success_at_end", "success_once", "eval_s", "ms_per_action"
// (the evaluation's wall time outside the environment's Reset and Step, per agent action)}.
void WriteFinalEvaluation(TaskRlEnv* env, RlAgent* agent, const TaskConfig& task, const RlConfig& config,
                          int64_t env_step, uint64_t seed, int episodes, const std::string& out) {
  const auto t0 = std::chrono::steady_clock::now();
  const int64_t steps_before = env->steps();
  const double env_s_before = env->env_s();
  Json eval = {{"split", "test"}, {"env_step", env_step}, {"seed_start", task.eval.seed_start}};
  Json list = Json::array();
  double sum_return = 0.0, at_end = 0.0, once = 0.0;
  for (int j = 0; j < episodes; ++j) {
    const uint64_t episode_seed = static_cast<uint64_t>(task.eval.seed_start + j);
    const int64_t before = env->steps();
    const EvalResult r = EvaluateAgent(
        env, agent, [episode_seed](int64_t) { return episode_seed; }, 1, config.loop.action_repeat, env_step,
        Mix64(seed ^ HashString("final_test_eval") ^ Mix64(static_cast<uint64_t>(j) + 1)));
    list.push_back({{"seed", episode_seed},
                    {"return", r.mean_return},
                    {"success_at_end", r.success > 0.5},
                    {"success_once", r.success_once > 0.5},
                    {"length", env->steps() - before}});
    sum_return += r.mean_return;
    at_end += r.success;
    once += r.success_once;
  }
  const double eval_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double actions = static_cast<double>(env->steps() - steps_before) / config.loop.action_repeat;
  eval["episodes"] = std::move(list);
  eval["mean_return"] = sum_return / episodes;
  eval["success_at_end"] = at_end / episodes;
  eval["success_once"] = once / episodes;
  eval["eval_s"] = eval_s;
  eval["ms_per_action"] = actions > 0 ? 1000.0 * (eval_s - (env->env_s() - env_s_before)) / actions : 0.0;
  WriteFileAtomic(RlEvalPath(out), DumpJson(eval) + "\n");
}

void CheckArgs(const ParsedArgs& args, const TaskConfig& task) {
  const std::string obs = args.get("obs");
  if (obs != "state" && obs != "rgb")
    throw ConfigError({"--obs"}, "expected state or rgb, found '" + obs + "'");
  if (std::find(task.observations.begin(), task.observations.end(), obs) == task.observations.end()) {
    throw ConfigError({"--obs"}, "task '" + task.name + "' does not offer observation mode '" + obs + "'");
  }
  const std::vector<std::string> kinds = RlAgentKinds();
  if (std::find(kinds.begin(), kinds.end(), args.get("agent")) == kinds.end()) {
    throw ConfigError({"--agent"},
                      "unknown agent '" + args.get("agent") + "' (available: " + Join(kinds) + ")");
  }
  if (args.GetInt64("steps") < 1) throw ConfigError({"--steps"}, "must be >= 1");
  if (args.GetInt64("seed") < 0) throw ConfigError({"--seed"}, "must be >= 0");
  const int64_t final_eval = args.GetInt64("final-eval-episodes");
  if (final_eval < 0 || final_eval > task.eval.episodes) {
    throw ConfigError({"--final-eval-episodes"}, "must be in [0, " + std::to_string(task.eval.episodes) +
                                                     "] (the test seeds of task '" + task.name + "')");
  }
}

// A resumed run must continue with the config and task it started with.
void CheckResumedRunMatches(const ParsedArgs& args, const std::string& out, const std::string& config_yaml,
                            const std::string& task_yaml) {
  if (!args.flag("resume")) return;
  const std::string config_path = out + "/config.yaml", task_path = out + "/task.yaml";
  if (FileExists(config_path) && ReadFile(config_path) != config_yaml) {
    throw ConfigError({"--config"}, "differs from the config of the run being resumed (" + config_path +
                                        "); resume with that config");
  }
  if (FileExists(task_path) && ReadFile(task_path) != task_yaml) {
    throw ConfigError({"--task"}, "differs from the task of the run being resumed (" + task_path +
                                      "); resume with the same --task and --set values");
  }
}

int RunRl(const ParsedArgs& args) {
  ApplyThreads(args, 1);
  const std::vector<std::string> sets = SetValues(args, {"task", "rl"});
  const TaskConfig task = LoadTaskConfig(args.get("task"), sets);
  CheckArgs(args, task);
  const RlConfig config = LoadRlConfig(args, sets);
  const std::string out = args.get("out"), obs = args.get("obs");
  const uint64_t seed = static_cast<uint64_t>(args.GetInt64("seed"));
  MakeDirs(out);
  CheckResumedRunMatches(args, out, ToYaml(config), RecordedTaskYaml(task));
  std::filesystem::remove(RlEvalPath(out));  // an earlier final evaluation is not this run's
  WriteFileAtomic(out + "/config.yaml", ToYaml(config));
  WriteFileAtomic(out + "/task.yaml", RecordedTaskYaml(task));
  TaskRlEnv env(task, obs);
  std::unique_ptr<RlAgent> agent =
      MakeRlAgent(args.get("agent"), config, obs, env.dims(), env.action_dim(), seed);
  LoopOptions options;
  options.total_steps = args.GetInt64("steps");
  options.seed = seed;
  options.out_dir = out;
  options.resume = args.flag("resume");
  options.train_seed = [&task](int64_t i) { return TrainSeed(task, i); };
  options.eval_seed = [&task](int64_t j) { return static_cast<uint64_t>(task.validation.seed_start + j); };
  ProgressBar bar("rl " + task.name + " " + agent->kind() + " (" + obs + ")", options.total_steps);
  if (!args.flag("quiet"))
    options.on_episode = [&bar](const Json& l) { bar.Update(l["env_step"].get<int64_t>(), Status(l)); };
  OnlineLoop loop(&env, agent.get(), config.loop, options);
  const LoopSummary s = loop.Run();
  if (!args.flag("quiet")) bar.Finish();
  WriteReturnsPlot(out, task.name + " " + agent->kind() + " (" + obs + "), seed " + std::to_string(seed));
  std::cout << "trained " << agent->kind() << " on " << task.name << " (" << obs << ") for " << s.env_steps
            << " environment steps (" << s.episodes << " episodes, " << s.updates << " updates) in "
            << FormatDuration(s.wall_s)
            << (s.resumed ? " (resumed at step " + std::to_string(s.resumed_from_step) + ")" : "");
  if (s.final_eval_return) {
    std::cout << "; validation return " << FormatFixed(*s.final_eval_return, 2) << ", success "
              << FormatFixed(*s.final_eval_success, 2);
  }
  if (const int n = args.GetInt("final-eval-episodes"); n > 0) {
    WriteFinalEvaluation(&env, agent.get(), task, config, s.env_steps, seed, n, out);
    const Json eval = ReadJsonFile(RlEvalPath(out));
    std::cout << "; test return " << FormatFixed(eval["mean_return"].get<double>(), 2) << ", success "
              << FormatFixed(eval["success_at_end"].get<double>(), 2) << " (" << n << " test seeds)";
  }
  std::cout << "\nwrote " << RlLogPath(out) << ", " << RlCheckpointPath(out) << ", " << out
            << "/returns.png" << (args.GetInt("final-eval-episodes") > 0 ? ", " + RlEvalPath(out) : "") << "\n";
  return 0;
}

}  // namespace

Command RlCommand() {
  Command c;
  c.spec.name = "rl";
  c.spec.summary = "train an agent online by reinforcement learning (TD-MPC, DiffTOP-RL)";
  c.spec.description =
      "Trains an RL agent (rl/: TD-MPC with MPPI planning, or DiffTOP-RL: LM planning and the "
      "policy-gradient "
      "loss through the solver) online on a task's dense reward and writes into "
      "--out:\n"
      "train_log.jsonl (one line per episode: env_step, return, success, eval_return / eval_success on the\n"
      "validation seeds, wall_s), checkpoint.h5 and buffer_<step>.h5 (the whole state: --resume continues a "
      "killed "
      "run\n"
      "exactly), config.yaml, task.yaml and returns.png. Deterministic for a seed. docs/rl.md describes it.";
  c.spec.options = {
      {"task", "<name|file.yaml>", "registered task name or path of a task YAML file", "", true},
      {"agent", "<kind>", "agent (" + Join(RlAgentKinds()) + ")", "tdmpc"},
      {"obs", "<mode>", "observation mode: state or rgb", "state"},
      {"steps", "<n>", "environment steps to train for (the run ends at the first episode end past it)", "",
       true},
      {"seed", "<n>", "seed (initialization, exploration, batches)", "0"},
      {"out", "<dir>", "output directory (created)", "", true},
      {"config", "<file.yaml>", "RL config", "rl/configs/<agent>.yaml"},
      {"resume", "", "continue the run in --out from its last checkpoint", ""},
      {"final-eval-episodes", "<n>",
       "after training, evaluate the final agent on the first n test seeds of the task (its eval split) into "
       "eval.json",
       "0"},
      SetOption("task.* (the task config) or rl.* (the RL config, e.g. rl.loop.action_repeat=8)"),
      ThreadsOption("1"),
      {"quiet", "", "no progress bar", ""},
  };
  c.run = RunRl;
  return c;
}

}  // namespace difftop
