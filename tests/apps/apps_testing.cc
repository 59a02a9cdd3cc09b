#include "tests/apps/apps_testing.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>

#include "core/errors.h"
#include "core/paths.h"

#ifndef DIFFTOP_EXECUTABLE
#error "tests/CMakeLists.txt defines DIFFTOP_EXECUTABLE (the difftop binary) for the apps tests"
#endif

namespace difftop::testing {

namespace fs = std::filesystem;

SuitePlan PlanSuiteText(const std::string& yaml, const std::string& suite_file) {
  return PlanSuite(LoadSuiteConfigFromString(yaml, suite_file));
}

std::string PlanSuiteError(const std::string& yaml, const std::string& suite_file) {
  try {
    PlanSuiteText(yaml, suite_file);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

RunnerOptions QuietBenchOptions(const std::string& out, int workers) {
  RunnerOptions o;
  o.out_dir = out;
  o.workers = workers;
  o.executable = DIFFTOP_EXECUTABLE;
  o.progress = false;
  return o;
}

std::string WriteText(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
  return path;
}

int Shell(const std::string& command, std::string* output) {
  const std::string log =
      (fs::temp_directory_path() / ("difftop_shell_" + std::to_string(::getpid()) + ".log")).string();
  const int status = std::system((command + " > " + log + " 2>&1").c_str());
  *output = ReadFile(log);
  fs::remove(log);
  return WIFSIGNALED(status) ? 128 + WTERMSIG(status) : WEXITSTATUS(status);
}

}  // namespace difftop::testing
