#include "tests/tasks/task_config_testing.h"

#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/paths.h"
#include "tasks/registry.h"

namespace difftop::testing {

std::string EditedTaskYaml(const std::string& task, const std::string& from, const std::string& to) {
  std::string s = ReadFile(RepoRoot() + "/tasks/configs/" + task + ".yaml");
  const std::size_t at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at == std::string::npos) return s;
  return s.replace(at, from.size(), to);
}

std::string TaskConfigErrorOf(const std::string& yaml) {
  try {
    LoadTaskConfigFromString(yaml, "bad.yaml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace difftop::testing
