#pragma once
/// The explicit task registry (no static self-registration) and the task-config loader.
///
/// Adding a task: write the class (tasks/<name>.h/.cc), its YAML (tasks/configs/<name>.yaml), add one
/// line to TaskRegistry() in tasks/registry.cc, and it is covered by the contract test over the
/// registry (tests/tasks/task_contract_test.cc). docs/adding_a_task.md walks through it.

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "envs/task.h"

namespace difftop {

struct TaskEntry {
  std::string name;  // the class name used in YAML `class:` (and the default config's name)
  std::function<TaskSpec()> spec;
  std::function<std::unique_ptr<Task>(const TaskConfig&)> make;
};

/// Every task class, in a fixed order.
const std::vector<TaskEntry>& TaskRegistry();
const TaskEntry* FindTaskClass(const std::string& name);
/// Names of the shipped task configs (tasks/configs/*.yaml of the registered classes).
std::vector<std::string> RegisteredTaskNames();

/// A registered name ("lift_cube" -> <root>/tasks/configs/lift_cube.yaml) or the path of a YAML file.
/// Throws ConfigError for an unknown name, listing the registered ones.
std::string ResolveTaskPath(const std::string& name_or_path);

/// Loads and fully resolves a task config. First the variant's chain: a YAML with `base: <name>` (a
/// shipped config name, e.g. open_drawer, or the path of a task YAML relative to the variant's file) is
/// merged onto its base, loaded the same way (recursively; a cycle is a ConfigError naming the chain),
/// by the rules of core/yaml_merge.h: maps key by key, lists of named maps (objects, cameras) by name,
/// everything else replaced. The class comes from the base (its `class:`, else its name) unless the
/// variant says `class:`; the name is the variant's own: its `name:`, else its file's name without
/// .yaml. Then the `task.` overrides (`--set task.<path>=<value>`, core/yaml_merge.h) change the merged
/// tree. Then the typed schema, then the class's declared randomization ranges
/// and success parameters (unknown ones rejected, missing ones filled with the class's defaults),
/// required objects, metric names, joint parents, assets (meshes are loaded, textures must exist), and
/// the class's own checks (a task class's constructor may throw a located ConfigError; the loader
/// constructs it once). Every error is a located ConfigError naming the file that wrote the offending
/// key (the variant's or its base's, with line and column) or the --set flag that set it. Relative mesh
/// and texture paths are relative to the file that named them. `overrides` may hold --set values of
/// other scopes (policy.*): they are ignored here.
TaskConfig LoadTaskConfig(const std::string& name_or_path, const std::vector<std::string>& overrides = {});
/// The same from YAML text (e.g. the env_meta stored in a demonstration file); `file` names it in errors
/// (and a relative `base:` is relative to its directory).
TaskConfig LoadTaskConfigFromString(const std::string& yaml, const std::string& file,
                                    const std::vector<std::string>& overrides = {});

/// The resolved config as runs record it (checkpoints, task.yaml, demonstration files): ToYaml(config)
/// preceded by one comment line per --set override ("# --set task.horizon_steps=40"); exactly
/// ToYaml(config) when there are none.
std::string RecordedTaskYaml(const TaskConfig& config);

std::unique_ptr<Task> MakeTask(const TaskConfig& config);
inline std::unique_ptr<Task> MakeTask(const std::string& name_or_path) { return MakeTask(LoadTaskConfig(name_or_path)); }

}  // namespace difftop
