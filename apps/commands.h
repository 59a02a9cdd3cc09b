#pragma once
/// The `difftop` commands. Each is a CommandSpec (options with help) and a function; Main() dispatches.

#include <functional>
#include <string>
#include <vector>

#include "apps/cli.h"

namespace difftop {

struct Command {
  CommandSpec spec;
  std::function<int(const ParsedArgs&)> run;
  /// Internal commands (e.g. the benchmark's worker) are not listed by `difftop --help`.
  bool hidden = false;
};

/// Every command, in the order `difftop --help` lists them.
const std::vector<Command>& Commands();

/// Entry point of the program: returns the process exit status (0 success, 1 failure while running,
/// 2 bad input: a usage, configuration or data error, printed as "difftop <command>: <place>: ...", the
/// place as core/errors.h describes it, e.g. "difftop bench: --workers: must be >= 1 ...", and
/// kExitCellsFailed for a `bench` that ran to the end with failed cells).
int Main(int argc, char** argv);

/// `difftop bench`: every cell ran, and some failed (their count is printed on stderr).
inline constexpr int kExitCellsFailed = 3;

// One function per command (apps/<command>_command.cc).
Command RenderCommand();
Command ConfigCommand();
Command DemosCommand();
Command InspectCommand();
Command ReplayCommand();
Command TrainCommand();
Command EvalCommand();
Command BenchCommand();
Command BenchCellCommand();
Command ReportCommand();
Command RlCommand();

}  // namespace difftop
