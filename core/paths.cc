#include "core/paths.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/errors.h"

namespace difftop {

namespace fs = std::filesystem;

std::string RepoRoot() {
  if (const char* env = std::getenv("DIFFTOP_ROOT"); env != nullptr && env[0] != '\0') return env;
  return DIFFTOP_SOURCE_DIR;
}

bool FileExists(const std::string& path) {
  std::error_code ec;
  return fs::is_regular_file(path, ec);
}

bool NamesYamlFile(const std::string& name_or_path) {
  return name_or_path.find('/') != std::string::npos || name_or_path.ends_with(".yaml") ||
         name_or_path.ends_with(".yml");
}

std::string DirName(const std::string& path) {
  const fs::path p(path);
  const std::string d = p.parent_path().string();
  return d.empty() ? "." : d;
}

std::string ResolveAsset(const std::string& reference, const std::string& relative_to) {
  if (fs::path(reference).is_absolute()) {
    if (FileExists(reference)) return reference;
    throw DataError({reference, 0, 0}, "asset not found (an absolute path; check that the file exists)");
  }
  std::vector<std::string> tried;
  if (!relative_to.empty()) tried.push_back((fs::path(relative_to) / reference).string());
  tried.push_back((fs::path(RepoRoot()) / "assets" / reference).string());
  for (const std::string& t : tried) {
    if (FileExists(t)) return t;
  }
  std::string where;
  for (const std::string& t : tried) where += (where.empty() ? "" : ", ") + t;
  throw DataError({reference, 0, 0}, "asset not found; looked in: " + where +
                                         " (asset paths are relative to the YAML file or to assets/)");
}

void MakeDirs(const std::string& path) {
  std::error_code ec;
  fs::create_directories(path, ec);
  if (ec) throw ConfigError({path, 0, 0}, "cannot create directory: " + ec.message());
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DataError({path, 0, 0}, "cannot open the file");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string SelfExecutable() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw ConfigError({"/proc/self/exe"}, "cannot find this program's executable: " + ec.message());
  return p.string();
}

}  // namespace difftop
