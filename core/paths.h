#pragma once
/// Where difftop finds its own files (task configs, suites, assets) without installation.

#include <string>
#include <vector>

namespace difftop {

/// The repository root: $DIFFTOP_ROOT if set, else the source directory the program was built from.
std::string RepoRoot();

/// Resolves an asset reference such as "meshes/t_block.obj": an absolute path is used as is; a relative
/// one is looked up relative to `relative_to` (the directory of the YAML that named it) and then under
/// <root>/assets/. Throws DataError naming the reference and every place it looked.
std::string ResolveAsset(const std::string& reference, const std::string& relative_to = "");

/// Whether a value that is a registered name or a YAML path (--task, a variant's base:, a suite's task
/// or policy config) is a path: it holds a '/' or ends in .yaml / .yml. Anything else is a name.
bool NamesYamlFile(const std::string& name_or_path);

/// The directory part of a path ("a/b/c.yaml" -> "a/b"; "c.yaml" -> ".").
std::string DirName(const std::string& path);

bool FileExists(const std::string& path);

/// Creates a directory and its parents; throws ConfigError on failure.
void MakeDirs(const std::string& path);

/// Reads a whole file; throws DataError if it cannot be opened.
std::string ReadFile(const std::string& path);
/// The path of this process's executable (/proc/self/exe); ConfigError if it cannot be read. The runner
/// and the cell jobs start their workers with it.
std::string SelfExecutable();

}  // namespace difftop
