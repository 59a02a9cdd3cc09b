#pragma once
/// Checks of command-line values made before a command runs (Main calls CheckArgs on every parsed
/// command line), each a ConfigError located at the flag:
///  - paths: an option whose value names a file (value name "<file...>", or "<name|file.yaml>" when the
///    value is a path) must not be a directory, and one that names a directory ("<dir>", "<checkpoint
///    dir>") must not be an existing file; the same for positionals ("file.h5", "dir"):
///      --config: 'runs/' is a directory, expected a file (<file.yaml>)
///      --checkpoint: 'run/checkpoint.h5' is a file, expected a directory (<dir>): give the directory
///  - counts that size memory or time (--episodes, --steps) must lie within the
///    limits of core/limits.h, checked on the 64-bit value before anything narrows it:
///      --episodes: 1000000000 is out of range: expected 1 <= --episodes <= 1000000
/// A missing file is left to the code that opens it (it names the file and says what to do).

#include "apps/cli.h"

namespace difftop {

/// Throws ConfigError at the first flag or positional of `args` that breaks a rule above.
void CheckArgs(const CommandSpec& spec, const ParsedArgs& args);

}  // namespace difftop
