#include <iostream>

#include "apps/commands.h"
#include "core/yaml_io.h"
#include "tasks/registry.h"

namespace difftop {

Command ConfigCommand() {
  Command c;
  c.spec.name = "config";
  c.spec.summary = "print the fully resolved config of a task";
  c.spec.description =
      "Loads the task YAML (a registered name or a path), applies the defaults of the typed schema and of\n"
      "the task class, checks everything, and prints the result as YAML. Every run stores this resolved\n"
      "config beside its results.";
  c.spec.options = {{"task", "<name|file.yaml>", "registered task name or path of a task YAML file", "", true}};
  c.run = [](const ParsedArgs& args) {
    const TaskConfig config = LoadTaskConfig(args.get("task"));
    std::cout << "# resolved from " << config.source_file << "\n" << ToYaml(config);
    return 0;
  };
  return c;
}

}  // namespace difftop
