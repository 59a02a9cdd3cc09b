#include <iostream>

#include "apps/commands.h"
#include "apps/policies.h"
#include "core/errors.h"
#include "core/format.h"
#include "core/yaml_io.h"
#include "tasks/registry.h"

namespace difftop {
namespace {

void PrintTaskConfig(const ParsedArgs& args, const std::vector<std::string>& sets) {
  const TaskConfig config = LoadTaskConfig(args.get("task"), sets);
  std::cout << "# resolved from " << config.source_file << "\n";
  for (const std::string& base : config.base_files) std::cout << "# base: " << base << "\n";
  std::cout << RecordedTaskYaml(config);
}

void PrintPolicyConfig(const ParsedArgs& args, const std::vector<std::string>& sets) {
  const std::string kind = args.get("policy");
  const std::string path = args.has("config") ? args.get("config") : Policies().DefaultConfigPath(kind);
  std::cout << "# " << kind << " policy config resolved from " << path << "\n";
  for (const std::string& s : sets) std::cout << "# --set " << s << "\n";
  std::cout << Policies().ResolvedConfigYaml(kind, path, sets);
}

}  // namespace

Command ConfigCommand() {
  Command c;
  c.spec.name = "config";
  c.spec.summary = "print the fully resolved config of a task or of a policy";
  c.spec.description =
      "--task: loads the task YAML (a registered name or a path), merges a variant onto its base (`base:`,\n"
      "recursively), applies the --set task.* overrides, the defaults of the typed schema and of the task\n"
      "class, checks everything, and prints the result as YAML. Every run stores this resolved config\n"
      "beside its results. --policy: the same for a policy config (--config, else the policy's default),\n"
      "with the --set policy.* overrides: what `difftop train` would train with before --steps / --seed.";
  c.spec.options = {
      {"task", "<name|file.yaml>", "registered task name or path of a task YAML file", ""},
      {"policy", "<kind>", "print a policy config instead (" + Join(Policies().names()) + ")", ""},
      {"config", "<file.yaml>", "with --policy: the policy config", "the policy's default config"},
      SetOption("task.* with --task, policy.* with --policy"),
  };
  c.run = [](const ParsedArgs& args) {
    if (args.has("task") == args.has("policy")) {
      throw ConfigError({"--task"}, "give exactly one of --task <name|file.yaml> and --policy <kind>");
    }
    if (args.has("config") && !args.has("policy")) {
      throw ConfigError({"--config"}, "names a policy config: use it with --policy <kind>");
    }
    if (args.has("task")) {
      PrintTaskConfig(args, SetValues(args, {"task"}));
    } else {
      PrintPolicyConfig(args, SetValues(args, {"policy"}));
    }
    return 0;
  };
  return c;
}

}  // namespace difftop
