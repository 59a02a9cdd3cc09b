#pragma once
/// Helpers for the task-config tests: a shipped task YAML with one edit, and the located error (or its
/// absence) of loading a YAML text as a task.
#include <string>

namespace difftop::testing {

/// The shipped config tasks/configs/<task>.yaml with the first occurrence of `from` replaced by `to`
/// (a test failure if `from` does not occur).
std::string EditedTaskYaml(const std::string& task, const std::string& from, const std::string& to);

/// The ConfigError message of loading `yaml` as the task file "bad.yaml", or "(no error)".
std::string TaskConfigErrorOf(const std::string& yaml);

}  // namespace difftop::testing
