#include "tasks/registry.h"

#include <algorithm>

#include "core/paths.h"
#include "core/yaml_io.h"
#include "envs/render/mesh.h"
#include "tasks/lift_cube.h"
#include "tasks/open_drawer.h"
#include "tasks/peg_insertion.h"
#include "tasks/push_t.h"
#include "tasks/stack_cube.h"

namespace difftop {
namespace {

template <class T>
TaskEntry Entry(const std::string& name) {
  return TaskEntry{name, [] { return T::Spec(); },
                   [](const TaskConfig& c) -> std::unique_ptr<Task> { return std::make_unique<T>(c); }};
}

std::string Join(const std::vector<std::string>& v) {
  std::string s;
  for (const std::string& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

SourceLocation KeyLocation(const YAML::Node& map, const std::string& key, const std::string& file) {
  if (map.IsMap()) {
    for (auto it = map.begin(); it != map.end(); ++it) {
      if (it->first.Scalar() == key) return yaml_internal::Locate(file, it->first.Mark());
    }
  }
  return yaml_internal::Locate(file, map.Mark());
}

TaskConfig Resolve(const YAML::Node& root, const std::string& file) {
  TaskConfig config = LoadYamlNode<TaskConfig>(root, file, "task");
  config.source_file = file;
  if (config.task_class.empty()) config.task_class = config.name;
  const TaskEntry* entry = FindTaskClass(config.task_class);
  if (entry == nullptr) {
    std::vector<std::string> names;
    for (const TaskEntry& e : TaskRegistry()) names.push_back(e.name);
    const std::string key = root["class"] ? "class" : "name";
    throw ConfigError(KeyLocation(root, key, file), "unknown task class '" + config.task_class +
                                                        "' (registered: " + Join(names) +
                                                        "); a variant names its class with 'class: <name>'");
  }
  const TaskSpec spec = entry->spec();
  // Randomization ranges.
  std::vector<std::string> range_names;
  for (const TaskSpec::Range& r : spec.randomization) range_names.push_back(r.name);
  for (const auto& [name, range] : config.randomization) {
    auto it = std::find_if(spec.randomization.begin(), spec.randomization.end(),
                           [name = name](const TaskSpec::Range& r) { return r.name == name; });
    if (it == spec.randomization.end()) {
      throw ConfigError(KeyLocation(root["randomization"], name, file),
                        "unknown randomization range '" + name + "' for task class '" + config.task_class +
                            "' (valid: " + Join(range_names) + ")");
    }
    if (range.low.size() != it->low.size()) {
      throw ConfigError(range.where, "randomization range '" + name + "' needs " + std::to_string(it->low.size()) +
                                         " values in low and high (" + it->doc + "), found " +
                                         std::to_string(range.low.size()));
    }
  }
  for (const TaskSpec::Range& r : spec.randomization) {
    if (!config.randomization.count(r.name)) config.randomization[r.name] = RangeConfig{r.low, r.high, {}};
  }
  // Success parameters.
  std::vector<std::string> param_names;
  for (const TaskSpec::Param& p : spec.success) param_names.push_back(p.name);
  for (const auto& [name, value] : config.success) {
    auto it = std::find_if(spec.success.begin(), spec.success.end(),
                           [name = name](const TaskSpec::Param& p) { return p.name == name; });
    const SourceLocation where = KeyLocation(root["success"], name, file);
    if (it == spec.success.end()) {
      throw ConfigError(where, "unknown success parameter '" + name + "' for task class '" + config.task_class +
                                   "' (valid: " + Join(param_names) + ")");
    }
    if (value < it->min || value > it->max) {
      throw ConfigError(where, "success." + name + " = " + yaml_internal::FormatDouble(value) +
                                   " is out of range: expected " + yaml_internal::FormatDouble(it->min) +
                                   " <= " + name + " <= " + yaml_internal::FormatDouble(it->max));
    }
  }
  for (const TaskSpec::Param& p : spec.success) {
    if (!config.success.count(p.name)) config.success[p.name] = p.value;
  }
  // Metrics.
  for (std::size_t i = 0; i < config.metrics.size(); ++i) {
    if (std::find(spec.metrics.begin(), spec.metrics.end(), config.metrics[i]) == spec.metrics.end()) {
      throw ConfigError(KeyLocation(root, "metrics", file), "unknown metric '" + config.metrics[i] +
                                                                "' for task class '" + config.task_class +
                                                                "' (valid: " + Join(spec.metrics) + ")");
    }
  }
  if (config.metrics.empty()) config.metrics = spec.metrics;
  // Objects the class needs.
  for (const std::string& name : spec.objects) {
    if (config.FindObject(name) == nullptr) {
      throw ConfigError(KeyLocation(root, "objects", file), "task class '" + config.task_class +
                                                                "' needs an object named '" + name + "'");
    }
  }
  // Joints hang on another object of the task.
  std::vector<std::string> object_names;
  for (const ObjectConfig& o : config.objects) object_names.push_back(o.name);
  for (const ObjectConfig& o : config.objects) {
    if (!o.joint) continue;
    if (o.joint->parent == o.name) {
      throw ConfigError(o.joint->where, "object '" + o.name + "': joint parent '" + o.name +
                                            "' is the object itself; name another object (objects: " +
                                            Join(object_names) + ")");
    }
    if (config.FindObject(o.joint->parent) == nullptr) {
      throw ConfigError(o.joint->where, "object '" + o.name + "': joint parent '" + o.joint->parent +
                                            "' is not an object (objects: " + Join(object_names) + ")");
    }
  }
  // Assets must exist and meshes must load (fail at load time, not mid-run).
  for (const ObjectConfig& o : config.objects) {
    if (o.geometry.shape == "mesh") {
      std::string path;
      try {
        path = ResolveAsset(o.geometry.mesh, DirName(file));
      } catch (const DataError& e) {
        throw ConfigError(o.geometry.where, "object '" + o.name + "': " + e.message());
      }
      try {
        LoadMesh(path, o.geometry.mesh_scale);
      } catch (const DataError& e) {
        throw ConfigError(o.geometry.where, "object '" + o.name + "': mesh '" + o.geometry.mesh + "' (" +
                                                path + "): " + e.message());
      }
    }
    if (!o.texture.empty()) {
      try {
        ResolveAsset(o.texture, DirName(file));
      } catch (const DataError& e) {
        throw ConfigError(o.geometry.where, "object '" + o.name + "': texture " + e.message());
      }
    }
  }
  // The class's own checks (its constructor throws a located ConfigError) run now, not at the first reset.
  entry->make(config);
  return config;
}

}  // namespace

const std::vector<TaskEntry>& TaskRegistry() {
  static const std::vector<TaskEntry> registry = {
      Entry<LiftCube>("lift_cube"),
      Entry<PushT>("push_t"),
      Entry<StackCube>("stack_cube"),
      Entry<PegInsertion>("peg_insertion"),
      Entry<OpenDrawer>("open_drawer"),
  };
  return registry;
}

const TaskEntry* FindTaskClass(const std::string& name) {
  for (const TaskEntry& e : TaskRegistry()) {
    if (e.name == name) return &e;
  }
  return nullptr;
}

std::vector<std::string> RegisteredTaskNames() {
  std::vector<std::string> names;
  for (const TaskEntry& e : TaskRegistry()) names.push_back(e.name);
  return names;
}

std::string ResolveTaskPath(const std::string& name_or_path) {
  if (name_or_path.find('/') != std::string::npos || name_or_path.ends_with(".yaml") ||
      name_or_path.ends_with(".yml")) {
    return name_or_path;
  }
  const std::string path = RepoRoot() + "/tasks/configs/" + name_or_path + ".yaml";
  if (!FileExists(path)) {
    throw ConfigError({"--task", 0, 0}, "unknown task '" + name_or_path + "' (registered: " +
                                            Join(RegisteredTaskNames()) + "; or give the path of a task YAML file)");
  }
  return path;
}

TaskConfig LoadTaskConfig(const std::string& name_or_path) {
  const std::string path = ResolveTaskPath(name_or_path);
  return Resolve(ParseYamlFile(path), path);
}

TaskConfig LoadTaskConfigFromString(const std::string& yaml, const std::string& file) {
  return Resolve(ParseYamlString(yaml, file), file);
}

std::unique_ptr<Task> MakeTask(const TaskConfig& config) {
  const TaskEntry* entry = FindTaskClass(config.task_class.empty() ? config.name : config.task_class);
  if (entry == nullptr) throw std::invalid_argument("MakeTask: unknown task class '" + config.task_class + "'");
  return entry->make(config);
}

}  // namespace difftop
