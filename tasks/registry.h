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

/// Loads and fully resolves a task config: typed schema, then the class's declared randomization ranges
/// and success parameters (unknown ones rejected, missing ones filled with the class's defaults),
/// required objects, metric names, joint parents, assets (meshes are loaded, textures must exist), and
/// the class's own checks (a task class's constructor may throw a located ConfigError; the loader
/// constructs it once). Every error is a located ConfigError.
TaskConfig LoadTaskConfig(const std::string& name_or_path);
/// The same from YAML text (e.g. the env_meta stored in a demonstration file); `file` names it in errors.
TaskConfig LoadTaskConfigFromString(const std::string& yaml, const std::string& file);

std::unique_ptr<Task> MakeTask(const TaskConfig& config);
inline std::unique_ptr<Task> MakeTask(const std::string& name_or_path) { return MakeTask(LoadTaskConfig(name_or_path)); }

}  // namespace difftop
