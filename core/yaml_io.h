#pragma once
/// Typed YAML loading (Drake-style): a config is a plain struct whose in-class default member values are
/// the single source of truth, plus a Serialize() that names its fields:
///
///   struct CameraConfig {
///     std::string name = "front";
///     int width = 84;
///     double fov_deg = 60.0;
///     std::string mount = "world";
///     template <class Archive>
///     void Serialize(Archive* a) {
///       a->Visit("name", &name);
///       a->Visit("width", &width, Constraint::Positive());
///       a->Visit("fov_deg", &fov_deg, Constraint::Range(1.0, 179.0));
///       a->Visit("mount", &mount, Constraint::OneOf({"world", "gripper"}));
///     }
///   };
///   CameraConfig c = LoadYamlFile<CameraConfig>("cam.yaml", "camera");
///   std::cout << ToYaml(c);   // the fully resolved config
///
/// Keys absent from the file keep their defaults. Unknown keys, values of the wrong type and values that
/// violate their constraint throw ConfigError located at the offending key:
///   cam.yaml:3:1: unknown key 'fov' in camera (valid: name, width, fov_deg, mount)
///   cam.yaml:2:8: 'width' in camera = -3 is out of range: expected width > 0
/// Code receives the typed struct, never a YAML::Node.
///
/// Supported field types: bool, integers, float, double, std::string, named enums (below),
/// std::vector<T>, std::array<T, N>, std::optional<T>, std::map<std::string, T>, and structs with
/// Serialize(). Serialize() may also call a->Location(&loc) to remember where the struct was written
/// (for checks made after loading) and a->Require(ok, message) for checks that involve several fields.
///
/// Enums: past the YAML boundary a choice is a scoped enum, never a string. An enum becomes a field type
/// by declaring its names with DIFFTOP_ENUM_NAMES beside it (found by argument-dependent lookup):
///
///   enum class BackwardMode { kImplicitGn, kUnroll };
///   DIFFTOP_ENUM_NAMES(BackwardMode, {BackwardMode::kImplicitGn, "implicit_gn"},
///                      {BackwardMode::kUnroll, "unroll"})
///
/// YAML holds the name ("mode: unroll"); an unknown name is a ConfigError listing the valid ones.
/// EnumName(e) and ParseEnum<E>(text) convert in code.
///
/// Validation of structs built in code (Ceres' Options::IsValid): IsValid(config, &error) checks every
/// constraint and Require() that the struct's Serialize() states, exactly as loading does, so a config
/// made in code is held to the same rules as one read from a file. CheckValid(config, who) throws
/// std::invalid_argument naming the field and the constraint; the objects that take a config (policies,
/// the trajectory optimizer, encoders, environments) call it in their constructors.

#include <yaml-cpp/yaml.h>

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "core/errors.h"

namespace difftop {

/// A constraint on a field's value, checked when it is loaded (elementwise for sequences).
class Constraint {
 public:
  Constraint() = default;
  /// lo <= x <= hi
  static Constraint Range(double lo, double hi);
  /// x > 0
  static Constraint Positive();
  /// x >= 0
  static Constraint NonNegative();
  /// x >= lo
  static Constraint AtLeast(double lo);
  /// x is one of `options` (strings).
  static Constraint OneOf(std::vector<std::string> options);
  /// The sequence or string is not empty.
  static Constraint NonEmpty();

  /// Empty if x satisfies the constraint; else the expectation, e.g. "expected 1 <= fov_deg <= 179".
  std::string CheckNumber(double x, const std::string& key) const;
  std::string CheckString(const std::string& s, const std::string& key) const;
  bool non_empty() const { return kind_ == Kind::kNonEmpty; }

 private:
  enum class Kind { kNone, kRange, kLowerOpen, kLower, kOneOf, kNonEmpty };
  Kind kind_ = Kind::kNone;
  double lo_ = 0.0, hi_ = 0.0;
  std::vector<std::string> options_;
};

/// One value of a named enum and its YAML name (see the file comment).
template <class E>
struct EnumEntry {
  E value;
  const char* name;
};

/// Declares the YAML names of enum `E` (in E's namespace, after its definition).
#define DIFFTOP_ENUM_NAMES(E, ...)                                              \
  inline std::span<const ::difftop::EnumEntry<E>> EnumEntries(E) {              \
    static constexpr ::difftop::EnumEntry<E> kEntries[] = {__VA_ARGS__};        \
    return kEntries;                                                            \
  }

/// An enum with DIFFTOP_ENUM_NAMES.
template <class E>
concept NamedEnum = std::is_enum_v<E> && requires(E e) {
  { EnumEntries(e) } -> std::convertible_to<std::span<const EnumEntry<E>>>;
};

/// The YAML name of `value` ("?" for a value outside the table, e.g. a cast integer).
template <NamedEnum E>
const char* EnumName(E value) {
  for (const EnumEntry<E>& e : EnumEntries(E{})) {
    if (e.value == value) return e.name;
  }
  return "?";
}
/// Every name of E, in declaration order.
template <NamedEnum E>
std::vector<std::string> EnumNames() {
  std::vector<std::string> names;
  for (const EnumEntry<E>& e : EnumEntries(E{})) names.emplace_back(e.name);
  return names;
}
/// The value named `text`, or nullopt.
template <NamedEnum E>
std::optional<E> ParseEnum(std::string_view text) {
  for (const EnumEntry<E>& e : EnumEntries(E{})) {
    if (text == e.name) return e.value;
  }
  return std::nullopt;
}

namespace yaml_internal {

template <class T, class = void>
struct HasSerialize : std::false_type {};
class ProbeArchive;
template <class T>
struct HasSerialize<T, std::void_t<decltype(std::declval<T&>().Serialize(static_cast<ProbeArchive*>(nullptr)))>>
    : std::true_type {};
class ProbeArchive {
 public:
  template <class T>
  void Visit(const char*, T*, const Constraint& = {}) {}
  void Location(SourceLocation*) {}
  void Require(bool, const std::string&) {}
};

template <class T>
struct IsVector : std::false_type {};
template <class T, class A>
struct IsVector<std::vector<T, A>> : std::true_type {};
template <class T>
struct IsArray : std::false_type {};
template <class T, std::size_t N>
struct IsArray<std::array<T, N>> : std::true_type {};
template <class T>
struct IsOptional : std::false_type {};
template <class T>
struct IsOptional<std::optional<T>> : std::true_type {};
template <class T>
struct IsStringMap : std::false_type {};
template <class T>
struct IsStringMap<std::map<std::string, T>> : std::true_type {};

/// Shortest decimal text that reads back to the same double.
std::string FormatDouble(double x);
std::string Describe(const YAML::Node& node);  // "'abc'", "a sequence", "a map", "null"
SourceLocation Locate(const std::string& file, const YAML::Mark& mark);
std::string JoinKeys(const std::vector<std::string>& keys);

}  // namespace yaml_internal

/// Which file each node of a YAML tree came from. yaml-cpp marks carry a line and column but no file, so a
/// tree merged from several files (a task variant and its base: tasks/registry.h) or changed by
/// command-line overrides (`--set`: core/yaml_merge.h) records here where each node was written, and a
/// YamlReadArchive given the sources locates every error in the node's own file:
///   base.yaml:12:7: 'friction_n' in task.objects[2].joint = -1 is out of range: expected friction_n >= 0
/// A node added by a flag is located at the flag alone, never at a made-up position:
///   --set task.horizon_steps=abc: 'horizon_steps' in task: expected an integer, found 'abc'
/// Nodes never added are attributed to the default file. Nodes are matched by identity (Node::is).
class YamlSources {
 public:
  explicit YamlSources(std::string default_file) : default_file_(std::move(default_file)) {}
  /// Attributes `node` and every node under it (map keys included) to `file`. Later additions win, so
  /// a node that an override made an alias of another is attributed to the override.
  void AddFile(const YAML::Node& node, const std::string& file);
  /// Attributes `node` and every node under it to the command-line flag `flag` (no line or column).
  void AddFlag(const YAML::Node& node, const std::string& flag);
  /// "<file>:<line>:<col>" of `node`, or its flag.
  SourceLocation Locate(const YAML::Node& node) const;
  /// The file (or flag) of `node`.
  const std::string& FileOf(const YAML::Node& node) const;
  /// Whether `node` came from a flag rather than a file.
  bool IsFlag(const YAML::Node& node) const;
  const std::string& default_file() const { return default_file_; }

 private:
  struct Entry {
    YAML::Node node;
    std::size_t origin;  // index into origins_
  };
  struct Origin {
    std::string name;
    bool flag;
  };
  void Add(const YAML::Node& node, std::size_t origin);
  const Origin* Find(const YAML::Node& node) const;

  std::string default_file_;
  std::vector<Origin> origins_;
  std::vector<Entry> entries_;
};

/// Reads one YAML map into a struct. Normally used through LoadYaml*().
class YamlReadArchive {
 public:
  /// `context` names the map in messages, e.g. "task.cameras[0]". With `sources` (kept by pointer: it
  /// must outlive the archive), errors name each node's own file or flag instead of `file`.
  YamlReadArchive(const YAML::Node& node, std::string file, std::string context,
                  const YamlSources* sources = nullptr);

  template <class T>
  void Visit(const char* key, T* value, const Constraint& constraint = {}) {
    visited_.push_back(key);
    if (!node_.IsMap()) return;
    const YAML::Node& map = node_;
    const YAML::Node child = map[key];
    if (!child.IsDefined()) return;
    ReadValue(child, KeyLocation(key), std::string("'") + key + "' in " + context_, key, value, constraint);
  }
  void Location(SourceLocation* where) const { *where = map_location_; }
  /// Throws a ConfigError at this map when !ok.
  void Require(bool ok, const std::string& message) const;
  /// Throws on keys that Serialize() did not visit.
  void Finish() const;

  /// Reads `node` into `*value` (any supported type) with full checking.
  template <class T>
  static void Read(const YAML::Node& node, const std::string& file, const std::string& context, T* value,
                   const YamlSources* sources = nullptr) {
    YamlReadArchive archive(node, file, context, sources);
    archive.ReadValue(node, archive.Where(node), context, context, value, Constraint());
  }

 private:
  /// Where `node` was written: its file (or flag) from the sources, else file_, at its mark.
  SourceLocation Where(const YAML::Node& node) const;
  SourceLocation KeyLocation(const char* key) const;
  [[noreturn]] void Fail(const SourceLocation& where, const std::string& message) const;
  void CheckNumber(double x, const SourceLocation& where, const std::string& what, const std::string& key,
                   const Constraint& c) const;

  template <class T>
  void ReadValue(const YAML::Node& node, const SourceLocation& where, const std::string& what,
                 const std::string& key, T* value, const Constraint& c) const {
    using yaml_internal::Describe;
    if constexpr (std::is_same_v<T, bool>) {
      if (!node.IsScalar() || !YAML::convert<bool>::decode(node, *value))
        Fail(where, what + ": expected true or false, found " + Describe(node));
    } else if constexpr (std::is_integral_v<T>) {
      long long v = 0;
      if (!node.IsScalar() || !YAML::convert<long long>::decode(node, v))
        Fail(where, what + ": expected an integer, found " + Describe(node));
      if constexpr (std::is_unsigned_v<T>) {
        if (v < 0) Fail(where, what + ": expected a non-negative integer, found " + Describe(node));
      }
      if (static_cast<long long>(static_cast<T>(v)) != v)
        Fail(where, what + ": integer " + std::to_string(v) + " does not fit the field");
      CheckNumber(static_cast<double>(v), where, what, key, c);
      *value = static_cast<T>(v);
    } else if constexpr (std::is_floating_point_v<T>) {
      double v = 0.0;
      if (!node.IsScalar() || !YAML::convert<double>::decode(node, v))
        Fail(where, what + ": expected a number, found " + Describe(node));
      CheckNumber(v, where, what, key, c);
      *value = static_cast<T>(v);
    } else if constexpr (NamedEnum<T>) {
      const std::optional<T> parsed = node.IsScalar() ? ParseEnum<T>(node.Scalar()) : std::nullopt;
      if (!parsed) {
        Fail(where, what + " = " + Describe(node) + ": expected " + key +
                        " to be one of: " + yaml_internal::JoinKeys(EnumNames<T>()));
      }
      *value = *parsed;
    } else if constexpr (std::is_same_v<T, std::string>) {
      if (!node.IsScalar()) Fail(where, what + ": expected a string, found " + Describe(node));
      *value = node.Scalar();
      if (const std::string e = c.CheckString(*value, key); !e.empty())
        Fail(where, what + " = '" + *value + "': " + e);
    } else if constexpr (yaml_internal::IsOptional<T>::value) {
      if (node.IsNull()) {
        value->reset();
        return;
      }
      typename T::value_type inner{};
      if (value->has_value()) inner = **value;
      ReadValue(node, where, what, key, &inner, c);
      *value = std::move(inner);
    } else if constexpr (yaml_internal::IsVector<T>::value) {
      if (!node.IsSequence()) Fail(where, what + ": expected a sequence, found " + Describe(node));
      if (c.non_empty() && node.size() == 0) Fail(where, what + ": expected a non-empty sequence");
      T out(node.size());
      for (std::size_t i = 0; i < node.size(); ++i) {
        ReadElement(node[i], what, key, i, &out[i], c);
      }
      *value = std::move(out);
    } else if constexpr (yaml_internal::IsArray<T>::value) {
      if (!node.IsSequence() || node.size() != std::tuple_size_v<T>)
        Fail(where, what + ": expected a sequence of " + std::to_string(std::tuple_size_v<T>) + " values, found " +
                        Describe(node));
      for (std::size_t i = 0; i < node.size(); ++i) ReadElement(node[i], what, key, i, &(*value)[i], c);
    } else if constexpr (yaml_internal::IsStringMap<T>::value) {
      if (!node.IsMap()) Fail(where, what + ": expected a map, found " + Describe(node));
      T out;
      for (auto it = node.begin(); it != node.end(); ++it) {
        const std::string k = it->first.Scalar();
        typename T::mapped_type inner{};
        if (auto found = value->find(k); found != value->end()) inner = found->second;
        const std::string sub = StripQuotes(what) + "." + k;
        ReadNested(it->second, sub, &inner, c, Where(it->first));
        out[k] = std::move(inner);
      }
      *value = std::move(out);
    } else if constexpr (yaml_internal::HasSerialize<T>::value) {
      // A null (an empty document or "key:") means "all defaults".
      if (!node.IsMap() && !node.IsNull()) Fail(where, what + ": expected a map, found " + Describe(node));
      YamlReadArchive sub(node, file_, StripQuotes(what), sources_);
      value->Serialize(&sub);
      sub.Finish();
    } else {
      static_assert(sizeof(T) == 0, "YamlReadArchive: unsupported field type");
    }
  }

  template <class T>
  void ReadElement(const YAML::Node& node, const std::string& what, const std::string& /*key*/, std::size_t i,
                   T* value, const Constraint& c) const {
    const std::string sub = StripQuotes(what) + "[" + std::to_string(i) + "]";
    ReadNested(node, sub, value, c, Where(node));
  }

  template <class T>
  void ReadNested(const YAML::Node& node, const std::string& context, T* value, const Constraint& c,
                  const SourceLocation& where) const {
    if constexpr (yaml_internal::HasSerialize<T>::value) {
      if (!node.IsMap() && !node.IsNull())
        Fail(where, context + ": expected a map, found " + yaml_internal::Describe(node));
      YamlReadArchive sub(node, file_, context, sources_);
      value->Serialize(&sub);
      sub.Finish();
    } else {
      ReadValue(node, where, context, LastKey(context), value, c);
    }
  }

  // "'width' in camera" -> "camera.width"
  static std::string StripQuotes(const std::string& what);
  static std::string LastKey(const std::string& context);

  YAML::Node node_;
  std::string file_;
  std::string context_;
  const YamlSources* sources_ = nullptr;
  SourceLocation map_location_;
  std::vector<std::string> visited_;
};

/// Writes a struct as YAML (the resolved config).
class YamlWriteArchive {
 public:
  YamlWriteArchive() : node_(YAML::NodeType::Map) {}
  template <class T>
  void Visit(const char* key, const T* value, const Constraint& = {}) {
    if constexpr (yaml_internal::IsOptional<T>::value) {
      if (!value->has_value()) return;
    }
    node_[key] = Encode(*value);
  }
  void Location(SourceLocation*) const {}
  void Require(bool, const std::string&) const {}
  const YAML::Node& node() const { return node_; }

  template <class T>
  static YAML::Node Encode(const T& value) {
    if constexpr (std::is_same_v<T, bool>) {
      return YAML::Node(value ? "true" : "false");
    } else if constexpr (std::is_integral_v<T>) {
      return YAML::Node(std::to_string(value));
    } else if constexpr (std::is_floating_point_v<T>) {
      return YAML::Node(yaml_internal::FormatDouble(static_cast<double>(value)));
    } else if constexpr (NamedEnum<T>) {
      return YAML::Node(std::string(EnumName(value)));
    } else if constexpr (std::is_same_v<T, std::string>) {
      return YAML::Node(value);
    } else if constexpr (yaml_internal::IsOptional<T>::value) {
      return value.has_value() ? Encode(*value) : YAML::Node(YAML::NodeType::Null);
    } else if constexpr (yaml_internal::IsVector<T>::value || yaml_internal::IsArray<T>::value) {
      YAML::Node seq(YAML::NodeType::Sequence);
      for (const auto& v : value) seq.push_back(Encode(v));
      if constexpr (!yaml_internal::HasSerialize<typename T::value_type>::value) {
        seq.SetStyle(YAML::EmitterStyle::Flow);
      }
      return seq;
    } else if constexpr (yaml_internal::IsStringMap<T>::value) {
      YAML::Node map(YAML::NodeType::Map);
      for (const auto& [k, v] : value) map[k] = Encode(v);
      return map;
    } else if constexpr (yaml_internal::HasSerialize<T>::value) {
      YamlWriteArchive sub;
      const_cast<T&>(value).Serialize(&sub);
      return sub.node_;
    } else {
      static_assert(sizeof(T) == 0, "YamlWriteArchive: unsupported field type");
    }
  }

 private:
  YAML::Node node_;
};

/// Checks a struct's constraints without YAML (see IsValid). Keeps the first violation.
class ValidateArchive {
 public:
  explicit ValidateArchive(std::string context) : context_(std::move(context)) {}
  template <class T>
  void Visit(const char* key, const T* value, const Constraint& constraint = {}) {
    if (!error_.empty()) return;
    Check(context_.empty() ? std::string(key) : context_ + "." + key, key, *value, constraint);
  }
  void Location(SourceLocation*) const {}
  void Require(bool ok, const std::string& message) {
    if (!ok && error_.empty()) error_ = (context_.empty() ? "" : "in " + context_ + ": ") + message;
  }
  /// Empty when every constraint held.
  const std::string& error() const { return error_; }

  template <class T>
  void Check(const std::string& path, const std::string& key, const T& value, const Constraint& c) {
    if (!error_.empty()) return;
    if constexpr (std::is_same_v<T, bool>) {
    } else if constexpr (std::is_arithmetic_v<T>) {
      if (const std::string e = c.CheckNumber(static_cast<double>(value), key); !e.empty()) {
        error_ = path + " = " + yaml_internal::FormatDouble(static_cast<double>(value)) + " is out of range: " + e;
      }
    } else if constexpr (NamedEnum<T>) {
      if (std::string_view(EnumName(value)) == "?") {
        error_ = path + " = " + std::to_string(static_cast<long long>(value)) + ": not a valid value (valid: " +
                 yaml_internal::JoinKeys(EnumNames<T>()) + ")";
      }
    } else if constexpr (std::is_same_v<T, std::string>) {
      if (const std::string e = c.CheckString(value, key); !e.empty()) error_ = path + " = '" + value + "': " + e;
    } else if constexpr (yaml_internal::IsOptional<T>::value) {
      if (value.has_value()) Check(path, key, *value, c);
    } else if constexpr (yaml_internal::IsVector<T>::value || yaml_internal::IsArray<T>::value) {
      if (c.non_empty() && value.empty()) error_ = path + ": expected a non-empty sequence";
      for (std::size_t i = 0; i < value.size(); ++i) Check(path + "[" + std::to_string(i) + "]", key, value[i], c);
    } else if constexpr (yaml_internal::IsStringMap<T>::value) {
      for (const auto& [k, v] : value) Check(path + "." + k, k, v, c);
    } else if constexpr (yaml_internal::HasSerialize<T>::value) {
      ValidateArchive sub(path);
      const_cast<T&>(value).Serialize(&sub);
      if (!sub.error().empty()) error_ = sub.error();
    } else {
      static_assert(sizeof(T) == 0, "ValidateArchive: unsupported field type");
    }
  }

 private:
  std::string context_;
  std::string error_;
};

/// Whether `config` satisfies every constraint and Require() of its Serialize() (Ceres' IsValid). On
/// false, *error (if given) says which field broke which constraint, e.g.
/// "backward.truncate_steps = 0 is out of range: expected truncate_steps > 0".
template <class T>
bool IsValid(const T& config, std::string* error = nullptr) {
  ValidateArchive archive("");
  const_cast<T&>(config).Serialize(&archive);
  if (error != nullptr) *error = archive.error();
  return archive.error().empty();
}
/// IsValid, else std::invalid_argument("<who>: invalid config: <error>").
template <class T>
void CheckValid(const T& config, const std::string& who) {
  std::string error;
  if (!IsValid(config, &error)) throw std::invalid_argument(who + ": invalid config: " + error);
}

/// Parses YAML text; throws ConfigError "<file>:<line>:<col>: YAML syntax error: ...".
YAML::Node ParseYamlString(const std::string& text, const std::string& file);
/// Reads and parses a YAML file; a missing file is a ConfigError naming the path.
YAML::Node ParseYamlFile(const std::string& path);

/// Loads a struct from a parsed node; `context` names the top-level map in messages ("task").
template <class T>
T LoadYamlNode(const YAML::Node& node, const std::string& file, const std::string& context, T value = T{}) {
  YamlReadArchive::Read(node, file, context, &value);
  return value;
}
/// The same for a tree merged from several files or changed by flags: errors name each node's source.
template <class T>
T LoadYamlNode(const YAML::Node& node, const YamlSources& sources, const std::string& context, T value = T{}) {
  YamlReadArchive::Read(node, sources.default_file(), context, &value, &sources);
  return value;
}
template <class T>
T LoadYamlFile(const std::string& path, const std::string& context, T value = T{}) {
  return LoadYamlNode<T>(ParseYamlFile(path), path, context, std::move(value));
}
template <class T>
T LoadYamlString(const std::string& text, const std::string& file, const std::string& context, T value = T{}) {
  return LoadYamlNode<T>(ParseYamlString(text, file), file, context, std::move(value));
}

/// YAML text of any supported value (usually a config struct).
std::string EmitYaml(const YAML::Node& node);
template <class T>
std::string ToYaml(const T& value) {
  return EmitYaml(YamlWriteArchive::Encode(value));
}

}  // namespace difftop
