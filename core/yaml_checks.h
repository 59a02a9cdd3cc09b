#pragma once
/// Checks of YAML input made before and right after parsing, beside the typed schema (core/yaml_io.h):
///  - a YAML file must be a regular file of at most kMaxYamlFileBytes (checked before it is read, so a
///    directory or a huge file is refused at once instead of being parsed as an empty config, or read
///    into memory);
///  - a map must not name a key twice (yaml-cpp keeps every pair but a lookup finds the first, so the
///    second value would be ignored without a word). The error names both lines:
///      task.yaml:9:3: duplicate key 'mass_kg' (first at line 7): remove one of them
/// ParseYamlFile / ParseYamlString (core/yaml_io.h) call both, so every config loader gets them.

#include <cstdint>
#include <string>

#include <yaml-cpp/yaml.h>

namespace difftop {

/// The largest YAML file difftop reads: 16 MiB (the shipped configs are a few KiB).
inline constexpr std::uintmax_t kMaxYamlFileBytes = 16u << 20;

/// ConfigError naming `path` unless it is an existing regular file of at most kMaxYamlFileBytes (a missing
/// file is left to the reader, which names it).
void CheckYamlFileBeforeReading(const std::string& path);

/// ConfigError at the second occurrence of a key that a map of `node` (at any depth) names twice. Aliased
/// nodes are visited once, so the walk is linear in the text.
void CheckNoDuplicateYamlKeys(const YAML::Node& node, const std::string& file);

}  // namespace difftop
