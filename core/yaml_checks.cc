#include "core/yaml_checks.h"

#include <cstdio>
#include <filesystem>
#include <map>
#include <set>
#include <vector>

#include "core/errors.h"

namespace difftop {
namespace {

SourceLocation At(const std::string& file, const YAML::Mark& mark) {
  if (mark.is_null()) return {file, 0, 0};
  return {file, mark.line + 1, mark.column + 1};
}

std::string MiB(std::uintmax_t bytes) {
  const double mib = static_cast<double>(bytes) / (1024.0 * 1024.0);
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.1f MiB", mib);
  return buf;
}

// Checks one map's keys; returns nothing, throws at the second occurrence of a key.
void CheckMapKeys(const YAML::Node& map, const std::string& file) {
  std::map<std::string, YAML::Mark> seen;
  for (auto it = map.begin(); it != map.end(); ++it) {
    if (!it->first.IsScalar()) continue;
    const std::string& key = it->first.Scalar();
    const YAML::Mark mark = it->first.Mark();
    const auto [first, inserted] = seen.emplace(key, mark);
    if (!inserted) {
      throw ConfigError(At(file, mark), "duplicate key '" + key + "' (first at line " +
                                            std::to_string(first->second.line + 1) +
                                            "): YAML keeps only the first value; remove one of them");
    }
  }
}

}  // namespace

void CheckYamlFileBeforeReading(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status status = fs::status(path, ec);
  if (!fs::exists(status)) return;  // the reader says "cannot open the file"
  if (fs::is_directory(status)) {
    throw ConfigError({path, 0, 0}, "is a directory, expected a YAML file (give the path of the .yaml file)");
  }
  if (!fs::is_regular_file(status)) throw ConfigError({path, 0, 0}, "is not a regular file, expected a YAML file");
  const std::uintmax_t size = fs::file_size(path, ec);
  if (!ec && size > kMaxYamlFileBytes) {
    throw ConfigError({path, 0, 0}, "the file is " + MiB(size) + ", more than the limit of " +
                                        MiB(kMaxYamlFileBytes) + " for a YAML config: is this the right file?");
  }
}

void CheckNoDuplicateYamlKeys(const YAML::Node& root, const std::string& file) {
  // Iterative walk; containers are remembered by their position in the text, so an alias (which shares
  // its anchor's node, mark included) is walked once and a self-referencing anchor cannot loop.
  std::set<std::size_t> visited;
  std::vector<YAML::Node> stack = {root};
  while (!stack.empty()) {
    const YAML::Node node = stack.back();
    stack.pop_back();
    if (!node.IsMap() && !node.IsSequence()) continue;
    const YAML::Mark mark = node.Mark();
    if (!mark.is_null() && !visited.insert(static_cast<std::size_t>(mark.pos)).second) continue;
    std::vector<YAML::Node> children;
    if (node.IsMap()) {
      CheckMapKeys(node, file);
      for (auto it = node.begin(); it != node.end(); ++it) children.push_back(it->second);
    } else {
      for (auto it = node.begin(); it != node.end(); ++it) children.push_back(*it);
    }
    stack.insert(stack.end(), children.rbegin(), children.rend());  // walked in the order of the text
  }
}

}  // namespace difftop
