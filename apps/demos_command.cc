#include <iostream>

#include "apps/commands.h"
#include "core/demo_file.h"
#include "core/paths.h"
#include "tasks/demos.h"
#include "tasks/registry.h"

namespace difftop {

Command DemosCommand() {
  Command c;
  c.spec.name = "demos";
  c.spec.summary = "record scripted-expert demonstrations into an HDF5 file";
  c.spec.description =
      "Rolls out the task's scripted expert on the training seeds (demos.seed_start + 0..n-1) and writes a\n"
      "robomimic-like HDF5 file (layout: core/demo_file.h) whose data.attrs['env_meta'] holds the resolved\n"
      "task config. Only successful episodes are kept unless --keep-failed; the count of dropped ones is\n"
      "printed and stored in data.attrs['dropped'].";
  c.spec.options = {
      {"task", "<name|file.yaml>", "registered task name or path of a task YAML file", "", true},
      {"episodes", "<n>", "number of rollouts", "the task's demos.episodes"},
      {"obs", "<modes>", "comma-separated observation modes to store: state, rgb, pointcloud", "state"},
      {"out", "<file.h5>", "output file (overwritten)", "", true},
      {"keep-failed", "", "keep unsuccessful rollouts too", ""},
      SetOption("task.*", "env_meta holds the overridden config, headed by a '# --set ...' comment line each"),
  };
  c.run = [](const ParsedArgs& args) {
    const TaskConfig config = LoadTaskConfig(args.get("task"), SetValues(args, {"task"}));
    RecordOptions options;
    options.episodes = args.has("episodes") ? args.GetInt("episodes") : config.demos.episodes;
    options.observations = SplitList(args.get("obs"));
    options.keep_failed = args.flag("keep-failed");
    const std::string out = args.get("out");
    MakeDirs(DirName(out));
    const RecordStats s = RecordDemos(config, options, out);
    std::cout << "wrote " << out << ": " << s.kept << " demonstrations of " << config.name << " (expert succeeded on "
              << s.succeeded << "/" << s.attempted << " seeds; dropped " << s.dropped << ")\n";
    return 0;
  };
  return c;
}

Command InspectCommand() {
  Command c;
  c.spec.name = "inspect";
  c.spec.summary = "summarize a demonstration file";
  c.spec.positionals = {"file.h5"};
  c.run = [](const ParsedArgs& args) {
    const DemoFileInfo info = ReadDemoFileInfo(args.positionals()[0]);
    std::cout << "file:      " << info.path << "\n"
              << "task:      " << info.task << "\n"
              << "episodes:  " << info.num_demos << " (attempted " << info.attempted << ", dropped " << info.dropped
              << ")\n"
              << "samples:   " << info.total << "\n";
    int64_t lo = INT64_MAX, hi = 0;
    int successes = 0;
    for (const auto& e : info.episodes) {
      lo = std::min(lo, e.num_samples);
      hi = std::max(hi, e.num_samples);
      successes += e.success ? 1 : 0;
    }
    if (!info.episodes.empty()) {
      std::cout << "lengths:   min " << lo << ", mean " << static_cast<double>(info.total) / info.num_demos << ", max "
                << hi << "\n";
    }
    std::cout << "success:   " << successes << "/" << info.num_demos << "\n";
    std::map<std::string, int> modes;
    for (const auto& e : info.episodes) {
      if (!e.mode.empty()) ++modes[e.mode];
    }
    if (!modes.empty()) {
      std::cout << "modes:    ";
      for (const auto& [m, n] : modes) std::cout << " " << m << "=" << n;
      std::cout << "\n";
    }
    std::cout << "datasets (demo_0):\n";
    for (const auto& [name, d] : info.datasets) {
      std::cout << "  " << name << std::string(name.size() < 18 ? 18 - name.size() : 1, ' ') << h5::DTypeName(d.dtype)
                << " " << h5::ShapeToString(d.shape) << "\n";
    }
    return 0;
  };
  return c;
}

Command ReplayCommand() {
  Command c;
  c.spec.name = "replay";
  c.spec.summary = "replay a demonstration's actions and check that the states match";
  c.spec.description =
      "Rebuilds the environment from the file's env_meta alone, resets it with the demonstration's seed,\n"
      "replays the stored actions and compares the simulator state with the stored one at every step\n"
      "(bit for bit). Exit status 0 when they match, 1 otherwise.";
  c.spec.positionals = {"file.h5"};
  c.spec.options = {
      {"demo", "<k>", "demonstration index", "0"},
      {"video", "<file.mp4>", "also write a video of the replay", ""},
      {"camera", "<name>", "camera for the video", "the task's first camera"},
  };
  c.run = [](const ParsedArgs& args) {
    const ReplayReport r =
        ReplayDemo(args.positionals()[0], args.GetInt("demo"), args.get("video"), args.has("camera") ? args.get("camera") : "");
    std::cout << "replayed " << r.steps << " steps: states " << (r.states_match ? "match (bit-identical)" : "DIFFER")
              << ", max |diff| " << r.max_abs_state_diff;
    if (!r.states_match) std::cout << ", first at step " << r.first_mismatch_step;
    std::cout << "; success " << (r.success ? "yes" : "no") << "\n";
    if (args.has("video")) std::cout << "wrote " << args.get("video") << "\n";
    return r.states_match ? 0 : 1;
  };
  return c;
}

}  // namespace difftop
