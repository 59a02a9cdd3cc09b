#include <algorithm>
#include <cmath>
#include <iostream>

#include "apps/commands.h"
#include "apps/data_checks.h"
#include "apps/evaluate.h"
#include "apps/policies.h"
#include "core/errors.h"
#include "core/format.h"
#include "core/parallel.h"
#include "core/paths.h"
#include "core/yaml_io.h"
#include "tasks/registry.h"

namespace difftop {

Command TrainCommand() {
  Command c;
  c.spec.name = "train";
  c.spec.summary = "train a policy on demonstrations";
  c.spec.description =
      "Trains a registered policy on a demonstration file (record one with `difftop demos`) and writes into\n"
      "--out: checkpoint.h5 (networks, normalizers, optimizer state, and the resolved policy and task "
      "configs,\n"
      "so `difftop eval --checkpoint <dir>` needs nothing else), config.yaml (the resolved run config),\n"
      "task.yaml and train_log.jsonl (one line per logged step: step, train_loss, val_loss, lr, grad_norm;\n"
      "with --validation-every k, also one line per evaluation of the policy on the first\n"
      "--validation-episodes seeds of the task's validation range every k steps and at the last step:\n"
      "success rates, task metrics, training and wall time; learning/trainer.h).\n"
      "Training is deterministic for a seed. Registered policies: " +
      Join(Policies().names()) + ".";
  c.spec.options = {
      {"task", "<name|file.yaml>", "registered task name or path of a task YAML file", "", true},
      {"policy", "<kind>", "policy to train (" + Join(Policies().names()) + ")", "", true},
      {"obs", "<mode>", "observation mode: state, rgb or pointcloud (the demonstrations must hold it)", "",
       true},
      {"demos", "<file.h5>", "demonstration file recorded for the task", "", true},
      {"out", "<dir>", "output directory (created; existing files are replaced)", "", true},
      {"config", "<file.yaml>", "policy config", "baselines/configs/<policy>.yaml"},
      {"steps", "<n>", "override train.steps (a cosine schedule follows)", "the config's"},
      {"seed", "<n>", "override train.seed (initialization, batches, augmentation, split)", "the config's"},
      {"validation-every", "<k>", "evaluate on validation seeds every k steps and at the last step (0: off)", "0"},
      {"validation-episodes", "<n>", "episodes of each evaluation during training (the first n validation seeds)",
       "10"},
      {"base", "<checkpoint dir>", "trained base policy (residual, difftop, ibc seeded by another policy)",
       ""},
      SetOption("task.* (the task config) or policy.* (the policy config)",
                "the overridden task config is task.yaml, the --set values are listed under set: in config.yaml"),
      ThreadsOption(std::to_string(AvailableCores()) + " (the CPU cores)"),
      {"quiet", "", "no progress bar", ""},
  };
  c.run = [](const ParsedArgs& args) {
    ApplyThreads(args, AvailableCores());
    const std::vector<std::string> sets = SetValues(args, {"task", "policy"});
    const TaskConfig task = LoadTaskConfig(args.get("task"), sets);
    const std::string obs = args.get("obs");
    if (std::find(task.observations.begin(), task.observations.end(), obs) == task.observations.end()) {
      throw ConfigError({"--obs"}, "task '" + task.name + "' does not offer observation mode '" + obs +
                                       "' (it offers: " + Join(task.observations) + ")");
    }
    CheckDemosFitTask(args.get("demos"), task);  // apps/data_checks.h
    TrainRequest request;
    request.config_path = args.has("config") ? args.get("config") : "";
    request.obs_mode = obs;
    request.demos_path = args.get("demos");
    request.out_dir = args.get("out");
    request.task_name = task.name;
    request.task_config_yaml = RecordedTaskYaml(task);
    request.overrides = sets;
    if (args.has("steps")) request.steps = args.GetInt64("steps");
    if (args.has("seed")) {
      const int64_t seed = args.GetInt64("seed");
      if (seed < 0) throw ConfigError({"--seed"}, "must be >= 0");
      request.seed = static_cast<uint64_t>(seed);
    }
    request.progress = !args.flag("quiet");
    request.base_dir = args.get("base");
    if (args.has("validation-every")) request.validation_eval.every_steps = args.GetInt64("validation-every");
    if (args.has("validation-episodes")) request.validation_eval.episodes = static_cast<int>(args.GetInt64("validation-episodes"));
    if (request.validation_eval.every_steps < 0) throw ConfigError({"--validation-every"}, "must be >= 0");
    if (request.validation_eval.episodes < 1) throw ConfigError({"--validation-episodes"}, "must be >= 1");
    if (request.validation_eval.enabled()) {
      EvalOptions eval;
      eval.progress = false;
      request.evaluate = ValidationEvaluator(task, request.validation_eval, eval, {"--validation-episodes"});
    }
    const TrainedPolicy t = Policies().Train(args.get("policy"), request);
    std::cout << "trained " << t.policy->kind() << " on " << task.name << " (" << obs << ") for "
              << t.summary.steps << " steps in " << FormatDuration(t.summary.seconds) << ": train loss "
              << FormatSignificant(t.summary.first_loss, 4) << " -> "
              << FormatSignificant(t.summary.final_train_loss, 4);
    if (std::isfinite(t.summary.final_val_loss))
      std::cout << ", val loss " << FormatSignificant(t.summary.final_val_loss, 4);
    std::cout << "\nwrote " << CheckpointPath(request.out_dir) << "\n";
    return 0;
  };
  return c;
}

}  // namespace difftop
