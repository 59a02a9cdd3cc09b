#include "core/errors.h"

#include <cstdio>
#include <cstdlib>

namespace difftop {

std::string SourceLocation::ToString() const {
  if (line <= 0) return file;
  if (column <= 0) return file + ":" + std::to_string(line);
  return file + ":" + std::to_string(line) + ":" + std::to_string(column);
}

InputError::InputError(const SourceLocation& where, const std::string& message)
    : std::runtime_error(where.ToString() + ": " + message), where_(where), message_(message) {}

void CheckFailed(const char* file, int line, const char* condition, const std::string& message) {
  std::fprintf(stderr, "%s:%d: check failed: %s%s%s\n", file, line, condition, message.empty() ? "" : ": ",
               message.c_str());
  std::fflush(stderr);
  std::abort();
}

}  // namespace difftop
