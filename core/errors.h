#pragma once
/// Errors, in three channels (style.md):
///  1. User input (YAML, command line, assets, dataset files): ConfigError / DataError. Their messages
///     start with the place, and only a real one: "<file>:<line>:<col>: " in a text file (editors and
///     terminals jump there), "<file>:<line>: " where only the line is known (a JSON Lines record),
///     "<file>: " for a file as a whole, and the flag for a command-line value ("--workers: must be >= 1").
///     Binary files (HDF5, checkpoints) have no lines: "<file>: <object path>: ..." ("run/checkpoint.h5:
///     /metadata/policy_kind: ..."). Then the message names the key or dataset, says what was expected
///     and what was found, and how to fix it.
///  2. Programmer invariants: DIFFTOP_CHECK aborts with file and line (always on, also in Release).
///     Public entry points that take sized arguments throw std::invalid_argument instead.
///  3. Numerical failure: a status in the summary struct of the algorithm (never an exception).

#include <stdexcept>
#include <string>

namespace difftop {

/// A place in an input: a file (or a command-line flag, "--workers", or a command, "difftop train") and,
/// in a text file, the 1-based line and column; 0 means "not known": {"demos.h5"} is the whole file.
struct SourceLocation {
  std::string file;
  int line = 0;
  int column = 0;
  /// Only the parts that are known: "<file>:<line>:<col>" (line and column > 0), "<file>:<line>"
  /// (line > 0, column 0) or "<file>" (line 0).
  std::string ToString() const;
};

/// An error in user-supplied input that the user can fix. what() is "<where.ToString()>: <message>".
class InputError : public std::runtime_error {
 public:
  InputError(const SourceLocation& where, const std::string& message);
  const SourceLocation& where() const { return where_; }
  /// The message without the location prefix.
  const std::string& message() const { return message_; }

 private:
  SourceLocation where_;
  std::string message_;
};

/// A configuration file (YAML) or command-line value is wrong.
class ConfigError : public InputError {
 public:
  using InputError::InputError;
};

/// A data file (HDF5 demonstrations, checkpoint, asset) is missing, truncated or of another kind.
class DataError : public InputError {
 public:
  using InputError::InputError;
};

[[noreturn]] void CheckFailed(const char* file, int line, const char* condition, const std::string& message);

}  // namespace difftop

/// Always-on invariant check: aborts with file, line and the failed condition.
#define DIFFTOP_CHECK(cond)                                              \
  do {                                                                   \
    if (!(cond)) ::difftop::CheckFailed(__FILE__, __LINE__, #cond, ""); \
  } while (0)
#define DIFFTOP_CHECK_MSG(cond, msg)                                        \
  do {                                                                      \
    if (!(cond)) ::difftop::CheckFailed(__FILE__, __LINE__, #cond, (msg)); \
  } while (0)
