#include "tasks/registry.h"

#include <algorithm>
#include <filesystem>

#include "core/paths.h"
#include "core/yaml_io.h"
#include "core/yaml_merge.h"
#include "envs/render/mesh.h"
#include "tasks/cartpole_swingup.h"
#include "tasks/lift_cube.h"
#include "tasks/open_drawer.h"
#include "tasks/peg_insertion.h"
#include "tasks/push_t.h"
#include "tasks/reacher_easy.h"
#include "tasks/reach.h"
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

// Where `key` of `map` was written (the map itself when it lacks the key), in the file it came from.
SourceLocation KeyLocation(const YAML::Node& map, const std::string& key, const YamlSources& sources) {
  if (map.IsMap()) {
    for (auto it = map.begin(); it != map.end(); ++it) {
      if (it->first.Scalar() == key) return sources.Locate(it->first);
    }
  }
  return sources.Locate(map);
}

// ---- Variants: `base:` names the config a variant starts from (see registry.h). ----

std::string Stem(const std::string& path) {
  std::string s = path.substr(path.find_last_of('/') + 1);
  if (const std::size_t dot = s.rfind('.'); dot != std::string::npos && dot > 0) s = s.substr(0, dot);
  return s;
}

std::string Canonical(const std::string& path) {
  std::error_code ec;
  const std::filesystem::path p = std::filesystem::weakly_canonical(path, ec);
  return ec ? path : p.string();
}

// The file a variant's `base:` names: a shipped config name, or a path relative to the variant's file.
std::string ResolveBasePath(const YAML::Node& base, const std::string& variant_file, const YamlSources& sources) {
  if (!base.IsScalar() || base.Scalar().empty()) {
    throw ConfigError(sources.Locate(base), "base: expected the name of a task config or the path of a task YAML, "
                                            "found " + yaml_internal::Describe(base));
  }
  const std::string name = base.Scalar();
  const bool is_path = NamesYamlFile(name);
  if (!is_path) {
    const std::string path = RepoRoot() + "/tasks/configs/" + name + ".yaml";
    if (FileExists(path)) return path;
    throw ConfigError(sources.Locate(base), "unknown base task '" + name + "' (shipped: " +
                                                Join(RegisteredTaskNames()) +
                                                "; or the path of a task YAML, relative to this file)");
  }
  const std::string path = name.starts_with("/") ? name : DirName(variant_file) + "/" + name;
  if (!FileExists(path)) {
    throw ConfigError(sources.Locate(base), "base '" + name + "': no such file (looked for " + path +
                                                "; a relative path is relative to this file's directory)");
  }
  return path;
}

// Parses `path` (or takes `root`, already parsed) and, when it names a base, loads that (recursively)
// and merges this file onto it. `chain` holds the files that led here (a cycle is an error naming it).
YAML::Node LoadVariantTree(YAML::Node root, const std::string& path, YamlSources* sources,
                           std::vector<std::string>* chain, std::vector<std::string>* bases) {
  sources->AddFile(root, path);
  const YAML::Node& view = root;
  if (!root.IsMap() || !view["base"]) return root;
  const YAML::Node base = view["base"];
  const std::string base_path = ResolveBasePath(base, path, *sources);
  chain->push_back(Canonical(path));
  for (const std::string& seen : *chain) {
    if (seen != Canonical(base_path)) continue;
    std::string cycle;
    for (const std::string& f : *chain) cycle += f + " -> ";
    throw ConfigError(KeyLocation(root, "base", *sources), "the bases form a cycle: " + cycle + Canonical(base_path) +
                                                               " (a config cannot inherit from itself)");
  }
  bases->push_back(base_path);
  YAML::Node merged = LoadVariantTree(ParseYamlFile(base_path), base_path, sources, chain, bases);
  chain->pop_back();
  if (!merged.IsMap()) throw ConfigError({base_path}, "a base task config must be a map of keys");
  const YAML::Node& merged_view = merged;
  // The class comes from the base (its `class:`, else its name) unless the variant names one.
  if (!merged_view["class"] && merged_view["name"]) {
    YAML::Node key("class");
    sources->AddFile(key, base_path);
    merged.force_insert(key, merged_view["name"]);
  }
  // A variant's name is its own: stated, or its file's name.
  if (!view["name"]) {
    YAML::Node key("name"), value(Stem(path));
    sources->AddFile(key, path);
    sources->AddFile(value, path);
    root.force_insert(key, value);
  }
  root.remove("base");
  return MergeYaml(merged, root);
}

// ---- Resolution of the merged tree: one step per rule of LoadTaskConfig (registry.h). ----

const TaskEntry& ResolveClass(const YAML::Node& root, const YamlSources& sources, TaskConfig* config) {
  if (config->task_class.empty()) config->task_class = config->name;
  const TaskEntry* entry = FindTaskClass(config->task_class);
  if (entry == nullptr) {
    const std::string key = root["class"] ? "class" : "name";
    throw ConfigError(KeyLocation(root, key, sources), "unknown task class '" + config->task_class +
                                                           "' (registered: " + Join(RegisteredTaskNames()) +
                                                           "); a variant names its class with 'class: <name>' "
                                                           "or its base config with 'base: <name>'");
  }
  return *entry;
}

const TaskSpec::Range* FindRange(const TaskSpec& spec, const std::string& name) {
  for (const TaskSpec::Range& r : spec.randomization) {
    if (r.name == name) return &r;
  }
  return nullptr;
}

const TaskSpec::Param* FindParam(const TaskSpec& spec, const std::string& name) {
  for (const TaskSpec::Param& p : spec.success) {
    if (p.name == name) return &p;
  }
  return nullptr;
}

void ResolveRandomization(const YAML::Node& root, const YamlSources& sources, const TaskSpec& spec,
                          TaskConfig* config) {
  std::vector<std::string> range_names;
  for (const TaskSpec::Range& r : spec.randomization) range_names.push_back(r.name);
  for (const auto& entry : config->randomization) {
    const std::string& name = entry.first;
    const RangeConfig& range = entry.second;
    const TaskSpec::Range* declared = FindRange(spec, name);
    if (declared == nullptr) {
      throw ConfigError(KeyLocation(root["randomization"], name, sources),
                        "unknown randomization range '" + name + "' for task class '" + config->task_class +
                            "' (valid: " + Join(range_names) + ")");
    }
    if (range.low.size() != declared->low.size()) {
      throw ConfigError(range.where, "randomization range '" + name + "' needs " +
                                         std::to_string(declared->low.size()) + " values in low and high (" +
                                         declared->doc + "), found " + std::to_string(range.low.size()));
    }
  }
  for (const TaskSpec::Range& r : spec.randomization) {
    if (!config->randomization.count(r.name)) config->randomization[r.name] = RangeConfig{r.low, r.high, {}};
  }
}

void ResolveSuccess(const YAML::Node& root, const YamlSources& sources, const TaskSpec& spec, TaskConfig* config) {
  std::vector<std::string> param_names;
  for (const TaskSpec::Param& p : spec.success) param_names.push_back(p.name);
  for (const auto& entry : config->success) {
    const std::string& name = entry.first;
    const double value = entry.second;
    const TaskSpec::Param* declared = FindParam(spec, name);
    const SourceLocation where = KeyLocation(root["success"], name, sources);
    if (declared == nullptr) {
      throw ConfigError(where, "unknown success parameter '" + name + "' for task class '" + config->task_class +
                                   "' (valid: " + Join(param_names) + ")");
    }
    if (value < declared->min || value > declared->max) {
      throw ConfigError(where, "success." + name + " = " + yaml_internal::FormatDouble(value) +
                                   " is out of range: expected " + yaml_internal::FormatDouble(declared->min) +
                                   " <= " + name + " <= " + yaml_internal::FormatDouble(declared->max));
    }
  }
  for (const TaskSpec::Param& p : spec.success) {
    if (!config->success.count(p.name)) config->success[p.name] = p.value;
  }
}

void ResolveMetrics(const YAML::Node& root, const YamlSources& sources, const TaskSpec& spec, TaskConfig* config) {
  for (const std::string& metric : config->metrics) {
    if (std::find(spec.metrics.begin(), spec.metrics.end(), metric) == spec.metrics.end()) {
      throw ConfigError(KeyLocation(root, "metrics", sources), "unknown metric '" + metric + "' for task class '" +
                                                                   config->task_class + "' (valid: " +
                                                                   Join(spec.metrics) + ")");
    }
  }
  if (config->metrics.empty()) config->metrics = spec.metrics;
}

// The objects the class needs exist, and joints hang on another object of the task.
void CheckObjects(const YAML::Node& root, const YamlSources& sources, const TaskSpec& spec, const TaskConfig& config) {
  for (const std::string& name : spec.objects) {
    if (config.FindObject(name) == nullptr) {
      throw ConfigError(KeyLocation(root, "objects", sources), "task class '" + config.task_class +
                                                                   "' needs an object named '" + name + "'");
    }
  }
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
}

// The directory that a relative asset reference (`key` of object i) is relative to: that of the file
// that wrote it (a variant inherits its base's meshes), the current directory for a --set value.
std::string AssetDir(const YAML::Node& root, std::size_t i, const std::string& key, const YamlSources& sources) {
  const YAML::Node& objects = root["objects"];
  if (!objects.IsSequence() || i >= objects.size()) return DirName(sources.default_file());
  const YAML::Node& object = objects[i];
  const YAML::Node value = object[key];
  if (!value.IsDefined()) return DirName(sources.default_file());
  return sources.IsFlag(value) ? "." : DirName(sources.FileOf(value));
}

// Assets must exist and meshes must load (fail at load time, not mid-run).
void ResolveAssets(const YAML::Node& root, const YamlSources& sources, TaskConfig* config) {
  for (std::size_t i = 0; i < config->objects.size(); ++i) {
    ObjectConfig& o = config->objects[i];
    if (o.geometry.shape == "mesh") {
      o.geometry.source_dir = AssetDir(root, i, "mesh", sources);
      std::string path;
      try {
        path = ResolveAsset(o.geometry.mesh, o.geometry.source_dir);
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
      const std::string dir = AssetDir(root, i, "texture", sources);
      if (o.geometry.source_dir.empty()) o.geometry.source_dir = dir;
      try {
        ResolveAsset(o.texture, dir);
      } catch (const DataError& e) {
        throw ConfigError(o.geometry.where, "object '" + o.name + "': texture " + e.message());
      }
    }
  }
}

TaskConfig Resolve(const YAML::Node& root, const YamlSources& sources) {
  TaskConfig config = LoadYamlNode<TaskConfig>(root, sources, "task");
  config.source_file = sources.default_file();
  const TaskEntry& entry = ResolveClass(root, sources, &config);
  const TaskSpec spec = entry.spec();
  ResolveRandomization(root, sources, spec, &config);
  ResolveSuccess(root, sources, spec, &config);
  ResolveMetrics(root, sources, spec, &config);
  CheckObjects(root, sources, spec, config);
  ResolveAssets(root, sources, &config);
  // The class's own checks (its constructor throws a located ConfigError) run now, not at the first reset.
  entry.make(config);
  return config;
}

// Loads a task tree (its bases merged in), applies the task.* overrides and resolves it.
TaskConfig LoadTree(const YAML::Node& parsed, const std::string& file, const std::vector<std::string>& overrides) {
  YamlSources sources(file);
  std::vector<std::string> chain, bases;
  YAML::Node root = LoadVariantTree(parsed, file, &sources, &chain, &bases);
  ApplyOverrides(overrides, "task", &root, &sources);
  TaskConfig config = Resolve(root, sources);
  config.base_files = bases;
  config.overrides = OverridesOf(overrides, "task");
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
      Entry<CartpoleSwingup>("cartpole_swingup"),
      Entry<ReacherEasy>("reacher_easy"),
      Entry<Reach>("reach"),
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
  if (NamesYamlFile(name_or_path)) return name_or_path;
  const std::string path = RepoRoot() + "/tasks/configs/" + name_or_path + ".yaml";
  if (!FileExists(path)) {
    throw ConfigError({"--task", 0, 0}, "unknown task '" + name_or_path + "' (registered: " +
                                            Join(RegisteredTaskNames()) + "; or give the path of a task YAML file)");
  }
  return path;
}

TaskConfig LoadTaskConfig(const std::string& name_or_path, const std::vector<std::string>& overrides) {
  const std::string path = ResolveTaskPath(name_or_path);
  return LoadTree(ParseYamlFile(path), path, overrides);
}

TaskConfig LoadTaskConfigFromString(const std::string& yaml, const std::string& file,
                                    const std::vector<std::string>& overrides) {
  return LoadTree(ParseYamlString(yaml, file), file, overrides);
}

std::string RecordedTaskYaml(const TaskConfig& config) {
  std::string s;
  for (const std::string& o : config.overrides) s += "# --set " + o + "\n";
  return s + ToYaml(config);
}

std::unique_ptr<Task> MakeTask(const TaskConfig& config) {
  const TaskEntry* entry = FindTaskClass(config.task_class.empty() ? config.name : config.task_class);
  if (entry == nullptr) throw std::invalid_argument("MakeTask: unknown task class '" + config.task_class + "'");
  return entry->make(config);
}

}  // namespace difftop
