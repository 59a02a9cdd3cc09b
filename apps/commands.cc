#include "apps/commands.h"

#include <cstdio>
#include <iostream>

#include "apps/arg_checks.h"
#include "core/errors.h"

namespace difftop {

const std::vector<Command>& Commands() {
  static const std::vector<Command> commands = {
      ConfigCommand(),
      RenderCommand(),
      DemosCommand(),
      InspectCommand(),
      ReplayCommand(),
      TrainCommand(),
      EvalCommand(),
      RlCommand(),
      BenchCommand(),
      ReportCommand(),
      BenchCellCommand(),
  };
  return commands;
}

namespace {

std::string TopHelp() {
  std::string s =
      "usage: difftop <command> [options]\n\n"
      "difftop: a benchmark suite and policy library for learning robot manipulation from images and point\n"
      "clouds, centred on DiffTOP (differentiable trajectory optimization as a policy class).\n\ncommands:\n";
  for (const Command& c : Commands()) {
    if (c.hidden) continue;
    std::string name = "  " + c.spec.name;
    if (name.size() < 12) name += std::string(12 - name.size(), ' ');
    s += name + " " + c.spec.summary + "\n";
  }
  s += "\n`difftop <command> --help` describes every option of a command.\n";
  return s;
}

}  // namespace

int Main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty() || args[0] == "--help" || args[0] == "-h" || args[0] == "help") {
    std::cout << TopHelp();
    return args.empty() ? 2 : 0;
  }
  const std::string name = args[0];
  args.erase(args.begin());
  for (const Command& c : Commands()) {
    if (c.spec.name != name) continue;
    for (const std::string& a : args) {
      if (a == "--help" || a == "-h") {
        std::cout << CommandHelp(c.spec);
        return 0;
      }
    }
    try {
      const ParsedArgs parsed = ParseArgs(c.spec, args);
      CheckArgs(c.spec, parsed);
      return c.run(parsed);
    } catch (const InputError& e) {
      std::cerr << "difftop " << name << ": " << e.what() << "\n";
      return 2;
    } catch (const std::exception& e) {
      std::cerr << "difftop " << name << ": error: " << e.what() << "\n";
      return 1;
    }
  }
  std::cerr << "difftop: unknown command '" << name << "'\n\n" << TopHelp();
  return 2;
}

}  // namespace difftop
