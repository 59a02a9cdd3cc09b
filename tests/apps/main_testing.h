#pragma once
/// Runs the `difftop` command line in the test's own process.
#include <string>
#include <vector>

namespace difftop::testing {

/// Main() with `args` (without the program name): its exit status, and what it wrote to stderr in *err.
int RunMain(std::vector<std::string> args, std::string* err);

}  // namespace difftop::testing
