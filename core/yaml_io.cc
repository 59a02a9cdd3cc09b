#include "core/yaml_io.h"

#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>

#include "core/yaml_checks.h"

namespace difftop {

Constraint Constraint::Range(double lo, double hi) {
  Constraint c;
  c.kind_ = Kind::kRange;
  c.lo_ = lo;
  c.hi_ = hi;
  return c;
}
Constraint Constraint::Positive() {
  Constraint c;
  c.kind_ = Kind::kLowerOpen;
  c.lo_ = 0.0;
  return c;
}
Constraint Constraint::NonNegative() { return AtLeast(0.0); }
Constraint Constraint::AtLeast(double lo) {
  Constraint c;
  c.kind_ = Kind::kLower;
  c.lo_ = lo;
  return c;
}
Constraint Constraint::OneOf(std::vector<std::string> options) {
  Constraint c;
  c.kind_ = Kind::kOneOf;
  c.options_ = std::move(options);
  return c;
}
Constraint Constraint::NonEmpty() {
  Constraint c;
  c.kind_ = Kind::kNonEmpty;
  return c;
}

std::string Constraint::CheckNumber(double x, const std::string& key) const {
  using yaml_internal::FormatDouble;
  if (std::isnan(x)) return "expected a number, found NaN";
  switch (kind_) {
    case Kind::kRange:
      if (x < lo_ || x > hi_) return "expected " + FormatDouble(lo_) + " <= " + key + " <= " + FormatDouble(hi_);
      break;
    case Kind::kLowerOpen:
      if (!(x > lo_)) return "expected " + key + " > " + FormatDouble(lo_);
      break;
    case Kind::kLower:
      if (x < lo_) return "expected " + key + " >= " + FormatDouble(lo_);
      break;
    default:
      break;
  }
  return "";
}

std::string Constraint::CheckString(const std::string& s, const std::string& key) const {
  if (kind_ == Kind::kOneOf) {
    for (const std::string& o : options_) {
      if (o == s) return "";
    }
    return "expected " + key + " to be one of: " + yaml_internal::JoinKeys(options_);
  }
  if (kind_ == Kind::kNonEmpty && s.empty()) return "expected a non-empty string";
  return "";
}

namespace yaml_internal {

std::string FormatDouble(double x) {
  if (std::isnan(x)) return ".nan";
  if (std::isinf(x)) return x > 0 ? ".inf" : "-.inf";
  char buf[64];
  auto [end, ec] = std::to_chars(buf, buf + sizeof(buf), x);
  std::string s(buf, end);
  // Keep it recognisably a float in YAML ("1" -> "1.0") unless it uses an exponent.
  if (s.find_first_of(".e") == std::string::npos) s += ".0";
  return s;
}

std::string Describe(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Null:
      return "null";
    case YAML::NodeType::Scalar:
      return "'" + node.Scalar() + "'";
    case YAML::NodeType::Sequence:
      return "a sequence of " + std::to_string(node.size());
    case YAML::NodeType::Map:
      return "a map";
    default:
      return "nothing";
  }
}

SourceLocation Locate(const std::string& file, const YAML::Mark& mark) {
  if (mark.is_null()) return {file, 0, 0};
  return {file, mark.line + 1, mark.column + 1};
}

std::string JoinKeys(const std::vector<std::string>& keys) {
  std::string out;
  for (std::size_t i = 0; i < keys.size(); ++i) {
    if (i) out += ", ";
    out += keys[i];
  }
  return out;
}

}  // namespace yaml_internal

void YamlSources::AddFile(const YAML::Node& node, const std::string& file) {
  origins_.push_back({file, false});
  Add(node, origins_.size() - 1);
}

void YamlSources::AddFlag(const YAML::Node& node, const std::string& flag) {
  origins_.push_back({flag, true});
  Add(node, origins_.size() - 1);
}

void YamlSources::Add(const YAML::Node& node, std::size_t origin) {
  if (!node.IsDefined()) return;
  entries_.push_back({node, origin});
  if (node.IsMap()) {
    for (auto it = node.begin(); it != node.end(); ++it) {
      Add(it->first, origin);
      Add(it->second, origin);
    }
  } else if (node.IsSequence()) {
    for (std::size_t i = 0; i < node.size(); ++i) Add(node[i], origin);
  }
}

const YamlSources::Origin* YamlSources::Find(const YAML::Node& node) const {
  if (!node.IsDefined()) return nullptr;
  const YAML::Mark mark = node.Mark();
  // Newest first: an override that aliased an older node wins. The mark comparison is a cheap filter
  // (a node and its aliases share their data, mark included).
  for (auto it = entries_.rbegin(); it != entries_.rend(); ++it) {
    const YAML::Mark m = it->node.Mark();
    if (m.pos == mark.pos && m.line == mark.line && m.column == mark.column && it->node.is(node)) {
      return &origins_[it->origin];
    }
  }
  return nullptr;
}

SourceLocation YamlSources::Locate(const YAML::Node& node) const {
  const Origin* o = Find(node);
  if (o == nullptr) return yaml_internal::Locate(default_file_, node.Mark());
  if (o->flag) return {o->name, 0, 0};
  return yaml_internal::Locate(o->name, node.Mark());
}

const std::string& YamlSources::FileOf(const YAML::Node& node) const {
  const Origin* o = Find(node);
  return o == nullptr ? default_file_ : o->name;
}

bool YamlSources::IsFlag(const YAML::Node& node) const {
  const Origin* o = Find(node);
  return o != nullptr && o->flag;
}

YamlReadArchive::YamlReadArchive(const YAML::Node& node, std::string file, std::string context,
                                 const YamlSources* sources)
    : node_(node), file_(std::move(file)), context_(std::move(context)), sources_(sources) {
  map_location_ = Where(node_);
}

SourceLocation YamlReadArchive::Where(const YAML::Node& node) const {
  if (sources_ != nullptr) return sources_->Locate(node);
  return yaml_internal::Locate(file_, node.Mark());
}

SourceLocation YamlReadArchive::KeyLocation(const char* key) const {
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    if (it->first.IsScalar() && it->first.Scalar() == key) return Where(it->first);
  }
  return map_location_;
}

void YamlReadArchive::Fail(const SourceLocation& where, const std::string& message) const {
  throw ConfigError(where, message);
}

void YamlReadArchive::Require(bool ok, const std::string& message) const {
  if (!ok) Fail(map_location_, "in " + context_ + ": " + message);
}

void YamlReadArchive::CheckNumber(double x, const SourceLocation& where, const std::string& what,
                                  const std::string& key, const Constraint& c) const {
  if (const std::string e = c.CheckNumber(x, key); !e.empty()) {
    Fail(where, what + " = " + yaml_internal::FormatDouble(x) + " is out of range: " + e);
  }
}

void YamlReadArchive::Finish() const {
  if (!node_.IsMap()) {
    if (node_.IsNull() || !node_.IsDefined()) return;  // an empty document or section: all defaults
    Fail(map_location_, context_ + ": expected a map, found " + yaml_internal::Describe(node_));
  }
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    const std::string key = it->first.Scalar();
    bool known = false;
    for (const std::string& v : visited_) known = known || v == key;
    if (!known) {
      Fail(Where(it->first),
           "unknown key '" + key + "' in " + context_ + " (valid: " + yaml_internal::JoinKeys(visited_) + ")");
    }
  }
}

std::string YamlReadArchive::StripQuotes(const std::string& what) {
  // "'width' in camera" -> "camera.width"
  if (what.size() > 2 && what[0] == '\'') {
    const std::size_t close = what.find("' in ");
    if (close != std::string::npos) return what.substr(close + 5) + "." + what.substr(1, close - 1);
  }
  return what;
}

std::string YamlReadArchive::LastKey(const std::string& context) {
  std::string s = context;
  if (const std::size_t b = s.rfind('['); b != std::string::npos && s.back() == ']') s = s.substr(0, b);
  const std::size_t dot = s.rfind('.');
  return dot == std::string::npos ? s : s.substr(dot + 1);
}

YAML::Node ParseYamlString(const std::string& text, const std::string& file) {
  try {
    YAML::Node root = YAML::Load(text);
    CheckNoDuplicateYamlKeys(root, file);
    return root;
  } catch (const YAML::Exception& e) {
    throw ConfigError(yaml_internal::Locate(file, e.mark), "YAML syntax error: " + e.msg);
  }
}

YAML::Node ParseYamlFile(const std::string& path) {
  CheckYamlFileBeforeReading(path);
  std::ifstream in(path);
  if (!in) throw ConfigError({path, 0, 0}, "cannot open the file (check the path; relative paths are relative to the current directory)");
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseYamlString(ss.str(), path);
}

std::string EmitYaml(const YAML::Node& node) {
  YAML::Emitter out;
  out.SetIndent(2);
  out << node;
  return std::string(out.c_str()) + "\n";
}

}  // namespace difftop
