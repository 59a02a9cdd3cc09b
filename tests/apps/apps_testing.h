#pragma once
// Test helpers of the apps/ module shared by the suite, runner, cell-job, reliability and RL-suite tests:
// planning a suite from text, quiet bench options that run the built difftop binary, writing a file and
// running a shell command. (A fresh directory per test: ScratchDirTest in tests/baselines/baselines_testing.h.)
#include <string>

#include "apps/runner.h"
#include "apps/suite.h"

namespace difftop::testing {

/// The plan of the suite `yaml`, read as if from `suite_file` (relative paths resolve beside it).
SuitePlan PlanSuiteText(const std::string& yaml, const std::string& suite_file);

/// The ConfigError message of planning `yaml` (as PlanSuiteText); empty when it plans.
std::string PlanSuiteError(const std::string& yaml, const std::string& suite_file);

/// Options of a bench into `out` with `workers` workers, no progress lines, running the difftop binary
/// this test program was built with.
RunnerOptions QuietBenchOptions(const std::string& out, int workers);

/// Writes `text` to `path`; returns `path`.
std::string WriteText(const std::string& path, const std::string& text);

/// Runs `command` in a shell: its exit status (128 + the signal when killed), stdout and stderr together
/// in *output.
int Shell(const std::string& command, std::string* output);

}  // namespace difftop::testing
