#include "apps/arg_checks.h"

#include <cstdint>
#include <filesystem>
#include <string>

#include "core/errors.h"
#include "core/limits.h"
#include "core/paths.h"

namespace difftop {
namespace {

namespace fs = std::filesystem;

enum class PathKind { kNone, kFile, kNameOrFile, kDirectory };

// What a value name promises: "<file.yaml>", "<file.h5>", "<file.jsonl>" -> a file; "<name|file.yaml>" ->
// a registered name or a file; "<dir>", "<checkpoint dir>" -> a directory. "<file>" alone (a path relative
// to another option, e.g. bench-cell --demos) and everything else are not checked here.
PathKind KindOf(const std::string& value_name) {
  const std::string v = value_name.size() >= 2 && value_name.front() == '<' && value_name.back() == '>'
                            ? value_name.substr(1, value_name.size() - 2)
                            : value_name;
  if (v.starts_with("file.")) return PathKind::kFile;
  if (v.starts_with("name|file.")) return PathKind::kNameOrFile;
  if (v == "dir" || v.ends_with(" dir")) return PathKind::kDirectory;
  return PathKind::kNone;
}

void CheckPath(const SourceLocation& where, const std::string& value, PathKind kind, const std::string& shown) {
  if (kind == PathKind::kNone || value.empty()) return;
  if (kind == PathKind::kNameOrFile && !NamesYamlFile(value)) return;
  std::error_code ec;
  const fs::file_status status = fs::status(value, ec);
  if (!fs::exists(status)) return;
  if (kind != PathKind::kDirectory && fs::is_directory(status)) {
    throw ConfigError(where, "'" + value + "' is a directory, expected a file (" + shown + ")");
  }
  if (kind == PathKind::kDirectory && !fs::is_directory(status)) {
    throw ConfigError(where, "'" + value + "' is a file, expected a directory (" + shown +
                                 "): give the directory itself");
  }
}

struct CountLimit {
  const char* option;
  int64_t lo;
  double hi;
};

constexpr CountLimit kCountLimits[] = {
    {"episodes", 1, limits::kMaxEpisodes},
    {"steps", 1, limits::kMaxTrainSteps},
};

void CheckCount(const ParsedArgs& args, const CountLimit& limit) {
  if (!args.has(limit.option)) return;
  const int64_t v = args.GetInt64(limit.option);  // ConfigError at the flag when not an integer
  const auto hi = static_cast<int64_t>(limit.hi);
  if (v < limit.lo || v > hi) {
    const std::string flag = std::string("--") + limit.option;
    throw ConfigError({flag}, std::to_string(v) + " is out of range: expected " + std::to_string(limit.lo) +
                                  " <= " + flag + " <= " + std::to_string(hi));
  }
}

}  // namespace

void CheckArgs(const CommandSpec& spec, const ParsedArgs& args) {
  for (const OptionSpec& o : spec.options) {
    if (!args.has(o.name)) continue;
    CheckPath({"--" + o.name}, args.get(o.name), KindOf(o.value_name), o.value_name);
  }
  for (std::size_t i = 0; i < spec.positionals.size() && i < args.positionals().size(); ++i) {
    const std::string& name = spec.positionals[i];
    CheckPath({args.positionals()[i]}, args.positionals()[i], KindOf(name), "<" + name + ">");
  }
  for (const CountLimit& limit : kCountLimits) CheckCount(args, limit);
}

}  // namespace difftop
