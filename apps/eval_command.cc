#include <iostream>
#include <optional>

#include "apps/commands.h"
#include "apps/data_checks.h"
#include "apps/evaluate.h"
#include "apps/policies.h"
#include "core/atomic_file.h"
#include "core/errors.h"
#include "core/format.h"
#include "core/parallel.h"
#include "core/paths.h"
#include "learning/policy_checkpoint.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

EvalSplit ParseSplit(const std::string& text) {
  const std::optional<EvalSplit> split = ParseEnum<EvalSplit>(text);
  if (!split) {
    throw ConfigError({"--split"}, "must be one of " + Join(EnumNames<EvalSplit>()) + ", not '" + text + "'");
  }
  return *split;
}

}  // namespace

Command EvalCommand() {
  Command c;
  c.spec.name = "eval";
  c.spec.summary = "evaluate a trained policy on held-out seeds";
  c.spec.description =
      "Loads the policy and its task config from a checkpoint directory (`difftop train --out <dir>`), runs "
      "one\n"
      "episode per seed with receding-horizon execution of its action chunks, writes one JSON line per "
      "episode\n"
      "(task, policy, obs, seed, success_once, success_at_end, the task's metrics at the end and their "
      "maxima,\n"
      "steps, ms_per_action, numerical_failures, failure) and prints the success rate with its 95% Wilson\n"
      "interval. Seeds default to the task's test range (its `eval` split; --split validation: its validation\n"
      "split, the one to tune on; docs/protocol.md) and must not overlap the training seeds. Everything\n"
      "but ms_per_action is deterministic for a checkpoint and seeds. With --set task.*, the episodes run on\n"
      "the checkpoint's task config so changed (e.g. a stiffer drawer), written to <out stem>_task.yaml\n"
      "headed by the --set values.";
  c.spec.options = {
      {"checkpoint", "<dir>", "checkpoint directory written by `difftop train`", "", true},
      {"split", "<test|validation>", "the task's seed range to evaluate on", "test"},
      {"episodes", "<n>", "number of episodes", "the split's episodes (test: eval.episodes)"},
      {"seed-start", "<seed>", "first seed (seeds seed-start + 0 .. n-1)", "the split's seed_start (test: eval.seed_start)"},
      {"out", "<file.jsonl>", "per-episode results", "<checkpoint>/episodes.jsonl"},
      {"stop-after-success", "<steps>", "end an episode once success held this many steps (0: full horizon)",
       "0"},
      SetOption("task.* (the checkpoint's task config; the policy is the checkpoint's)"),
      ThreadsOption(std::to_string(AvailableCores()) + " (the CPU cores)"),
      {"quiet", "", "no progress bar", ""},
  };
  c.run = [](const ParsedArgs& args) {
    ApplyThreads(args, AvailableCores());
    const EvalSplit split = ParseSplit(args.get("split"));  // a bad flag fails before any work
    const std::string dir = args.get("checkpoint");
    std::unique_ptr<Policy> policy = Policies().Load(dir);
    const TaskConfig task = TaskConfigOfCheckpoint(dir, SetValues(args, {"task"}));
    const PolicyMetadata meta = ReadPolicyMetadata(CheckpointReader(CheckpointPath(dir)));
    CheckCheckpointFitsTask(CheckpointPath(dir), meta, task);  // apps/data_checks.h: before any episode
    const std::vector<uint64_t> seeds = EvalSeeds(
        task, split, args.has("seed-start") ? std::optional<int64_t>(args.GetInt64("seed-start")) : std::nullopt,
        args.has("episodes") ? std::optional<int>(args.GetInt("episodes")) : std::nullopt);
    CheckSeedsDisjoint(seeds, task, meta.train_seeds);
    EvalOptions options;
    options.stop_after_success_steps = args.GetInt("stop-after-success");
    if (options.stop_after_success_steps < 0) {
      throw ConfigError({"--stop-after-success"}, "must be >= 0 (steps; 0: the full horizon), got " +
                                                      std::to_string(options.stop_after_success_steps));
    }
    options.progress = !args.flag("quiet");
    options.label = "eval " + policy->kind() + " " + task.name;
    const std::string out = args.has("out") ? args.get("out") : dir + "/episodes.jsonl";
    CheckWritableDirectory(DirName(out), "--out");  // before any episode runs
    const std::vector<EpisodeRecord> records = Evaluate(policy.get(), task, seeds, options);
    WriteEpisodesJsonl(out, records);
    if (!task.overrides.empty()) {
      const std::string task_out = (out.ends_with(".jsonl") ? out.substr(0, out.size() - 6) : out) + "_task.yaml";
      WriteFileAtomic(task_out, RecordedTaskYaml(task));
      std::cout << "wrote " << task_out << " (the task config with the --set values)\n";
    }
    std::cout << policy->kind() << " (" << policy->observation_mode() << ") on " << task.name << ", seeds "
              << seeds.front() << ".." << seeds.back() << ":\n"
              << FormatSummary(Summarize(records)) << "wrote " << out << "\n";
    return 0;
  };
  return c;
}

}  // namespace difftop
