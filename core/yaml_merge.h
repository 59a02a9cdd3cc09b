#pragma once
/// Changing a parsed YAML tree before it is loaded into its typed struct (core/yaml_io.h): merging a
/// variant onto its base (task variants: tasks/registry.h) and command-line overrides (`--set`).
///
/// Merge rules (MergeYaml): maps merge key by key; a list of maps that all have a `name` merges with
/// another such list by name (an entry of the same name is merged key by key, a new name is appended in
/// order); every other value, and every other list, is replaced by the variant's. A map or list tagged
/// `!replace` replaces the base's whole (`cameras: !replace [{name: side, ...}]` drops the base's cameras).
///
///   base:    {horizon_steps: 100, objects: [{name: cube, size_m: [0.05, 0.05, 0.05]}, {name: table}]}
///   variant: {objects: [{name: cube, mass_kg: 0.2}, {name: lid}]}
///   merged:  {horizon_steps: 100, objects: [{name: cube, size_m: [...], mass_kg: 0.2}, {name: table},
///             {name: lid}]}
///
/// Overrides (`--set <scope>.<path>=<value>`, repeatable): <scope> says which config the override is for
/// ("task" or "policy": each command says which it takes), <path> is dotted keys into the YAML where a
/// list of named maps is indexed by name (task.objects.drawer.joint.friction_n) and any other list by
/// position (task.observations.0), and <value> is parsed as YAML (a scalar, a flow sequence [0.1, 0.2]
/// or a flow map). Missing keys are added (the typed schema then rejects unknown ones); a name that is
/// not in its list or a path through a plain value is an error. Every error names the flag:
///   --set task.objects.drawr.mass_kg=1: no object named 'drawr' (objects: table, cabinet, drawer)
/// and a bad value found by the typed schema is located at the flag too (YamlSources).

#include <yaml-cpp/yaml.h>

#include <string>
#include <vector>

#include "core/yaml_io.h"

namespace difftop {

/// Merges `variant` onto `base` (the rules above) and returns the merged tree. The merge is made in the
/// variant's nodes: a merged map or list is the variant's node, holding the base's entries first, in
/// the base's order, then the variant's new ones; so a check of a merged map as a whole (keys that must
/// agree) is located in the variant, the file that changed it. Nodes are moved as they are: their marks,
/// and their entries in a YamlSources, stay valid. Both trees are changed (parse them for this).
YAML::Node MergeYaml(const YAML::Node& base, const YAML::Node& variant);

/// Whether `node` is a non-empty list of maps that all have a scalar `name`.
bool IsNamedList(const YAML::Node& node);

/// One `--set` value, split: "task.objects.drawer.mass_kg=0.5" -> scope "task", path {objects, drawer,
/// mass_kg}, value "0.5".
struct YamlOverride {
  std::string text;  // as given on the command line
  std::string scope;
  std::vector<std::string> path;
  std::string value;
  /// "--set <text>", the place named by its errors.
  std::string flag() const { return "--set " + text; }
};

/// Splits one `--set` value; ConfigError at the flag for a missing '=', an empty path or key, or a scope
/// not in `scopes` (listing them).
YamlOverride ParseOverride(const std::string& text, const std::vector<std::string>& scopes);
/// ParseOverride of each (checks a command's --set values before any work starts).
void CheckOverrides(const std::vector<std::string>& texts, const std::vector<std::string>& scopes);

/// Applies, in order, every `--set` value of `texts` whose scope is `scope` to `*root` (the others are
/// left to their own config); the nodes it adds are attributed to their flag in `sources` (may be null).
void ApplyOverrides(const std::vector<std::string>& texts, const std::string& scope, YAML::Node* root,
                    YamlSources* sources);

/// The `--set` values of `texts` whose scope is `scope`.
std::vector<std::string> OverridesOf(const std::vector<std::string>& texts, const std::string& scope);

/// A struct from the YAML file at `path` with the `scope` overrides of `texts` applied first; errors
/// name the file, or the flag of an override.
template <class T>
T LoadYamlFileWithOverrides(const std::string& path, const std::string& context, const std::vector<std::string>& texts,
                            const std::string& scope) {
  YAML::Node root = ParseYamlFile(path);
  YamlSources sources(path);
  sources.AddFile(root, path);
  ApplyOverrides(texts, scope, &root, &sources);
  return LoadYamlNode<T>(root, sources, context);
}

}  // namespace difftop
