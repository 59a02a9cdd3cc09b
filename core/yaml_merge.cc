#include "core/yaml_merge.h"

#include <charconv>
#include <utility>

namespace difftop {
namespace {

// Node handles: `a = b` on a YAML::Node assigns b's contents into the node a refers to (it changes the
// tree), so handles are rebound with reset() and entries replaced with Rebind, never with operator=.
using Entries = std::vector<std::pair<YAML::Node, YAML::Node>>;

void Rebind(std::pair<YAML::Node, YAML::Node>* entry, const YAML::Node& key, const YAML::Node& value) {
  entry->first.reset(key);
  entry->second.reset(value);
}

constexpr const char* kReplaceTag = "!replace";

std::string Join(const std::vector<std::string>& v) {
  std::string s;
  for (const std::string& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

// The entries of a map, in order.
Entries MapEntries(const YAML::Node& map) {
  Entries out;
  for (auto it = map.begin(); it != map.end(); ++it) out.emplace_back(it->first, it->second);
  return out;
}

// Replaces the entries of `map` by `entries` in place (the map node keeps its identity and mark).
void SetEntries(YAML::Node map, const Entries& entries) {
  std::vector<std::string> keys;
  for (auto it = map.begin(); it != map.end(); ++it) keys.push_back(it->first.Scalar());
  for (const std::string& k : keys) map.remove(k);
  for (const auto& entry : entries) map.force_insert(entry.first, entry.second);
}

Entries::iterator FindKey(Entries& entries, const std::string& key) {
  for (auto it = entries.begin(); it != entries.end(); ++it) {
    if (it->first.IsScalar() && it->first.Scalar() == key) return it;
  }
  return entries.end();
}

std::string NameOf(const YAML::Node& entry) {
  const YAML::Node& e = entry;
  return e["name"].Scalar();
}

YAML::Node MergeValue(const YAML::Node& base, const YAML::Node& variant);

// Maps: the base's keys in order (values merged or replaced), then the variant's new keys, written into
// the variant's map node.
YAML::Node MergeMaps(const YAML::Node& base, YAML::Node variant) {
  Entries entries = MapEntries(base);
  for (auto it = variant.begin(); it != variant.end(); ++it) {
    auto found = FindKey(entries, it->first.Scalar());
    if (found == entries.end()) {
      entries.emplace_back(it->first, it->second);
    } else {
      Rebind(&*found, it->first, MergeValue(found->second, it->second));
    }
  }
  SetEntries(variant, entries);
  return variant;
}

// Lists of named maps: the base's entries in order (an entry the variant names merged), then the
// variant's new names, written into the variant's list node.
YAML::Node MergeNamedLists(const YAML::Node& base, YAML::Node variant) {
  std::vector<YAML::Node> out, added;
  for (std::size_t i = 0; i < base.size(); ++i) out.push_back(base[i]);
  for (std::size_t i = 0; i < variant.size(); ++i) added.push_back(variant[i]);
  for (const YAML::Node& entry : added) {
    bool merged = false;
    for (YAML::Node& o : out) {
      if (!merged && NameOf(o) == NameOf(entry)) {
        o.reset(MergeMaps(o, entry));
        merged = true;
      }
    }
    if (!merged) out.push_back(entry);
  }
  while (variant.size() > 0) variant.remove(std::size_t{0});
  for (const YAML::Node& o : out) variant.push_back(o);
  return variant;
}

YAML::Node MergeValue(const YAML::Node& base, const YAML::Node& variant) {
  if (variant.Tag() == kReplaceTag) return variant;
  if (base.IsMap() && variant.IsMap()) return MergeMaps(base, variant);
  if (IsNamedList(base) && IsNamedList(variant)) return MergeNamedLists(base, variant);
  return variant;
}

[[noreturn]] void Fail(const YamlOverride& o, const std::string& message) {
  throw ConfigError({o.flag(), 0, 0}, message);
}

// "objects" -> "object" (names the entries of a list in messages).
std::string Singular(const std::string& key) {
  return key.size() > 1 && key.back() == 's' ? key.substr(0, key.size() - 1) : key + " entry";
}

std::string Dotted(const YamlOverride& o, std::size_t n) {
  std::string s = o.scope;
  for (std::size_t i = 0; i < n; ++i) s += "." + o.path[i];
  return s;
}

// The index of path[k] in the list `seq` (reached by path[0..k-1]): by name in a list of named maps,
// else by position.
std::size_t ListIndex(const YAML::Node& seq, const YamlOverride& o, std::size_t k) {
  const std::string& key = o.path[k];
  const std::string list = k == 0 ? o.scope : o.path[k - 1];
  if (IsNamedList(seq)) {
    std::vector<std::string> names;
    for (std::size_t i = 0; i < seq.size(); ++i) {
      names.push_back(NameOf(seq[i]));
      if (names.back() == key) return i;
    }
    Fail(o, "no " + Singular(list) + " named '" + key + "' (" + list + ": " + Join(names) + ")");
  }
  std::size_t index = 0;
  const auto [end, ec] = std::from_chars(key.data(), key.data() + key.size(), index);
  if (ec != std::errc() || end != key.data() + key.size() || index >= seq.size()) {
    Fail(o, "'" + Dotted(o, k) + "' is a list of " + std::to_string(seq.size()) + " (index it with 0.." +
                std::to_string(seq.size() == 0 ? 0 : seq.size() - 1) + "), not '" + key + "'");
  }
  return index;
}

YAML::Node ParseValue(const YamlOverride& o) {
  try {
    return YAML::Load(o.value);
  } catch (const YAML::Exception& e) {
    Fail(o, "the value '" + o.value + "' is not YAML: " + e.msg);
  }
}

// Sets path[k] of the map `map` to `value` (keeping the order of keys); attributes new nodes to the flag.
void SetInMap(YAML::Node map, const YamlOverride& o, std::size_t k, const YAML::Node& value, YamlSources* sources) {
  YAML::Node key(o.path[k]);
  if (sources != nullptr) {
    sources->AddFlag(key, o.flag());
    sources->AddFlag(value, o.flag());
  }
  Entries entries = MapEntries(map);
  auto it = FindKey(entries, o.path[k]);
  if (it == entries.end()) {
    entries.emplace_back(key, value);
  } else {
    Rebind(&*it, key, value);
  }
  SetEntries(map, entries);
}

// The child path[k] of `node`, created (an empty map) when a map lacks it.
YAML::Node Descend(YAML::Node node, const YamlOverride& o, std::size_t k, YamlSources* sources) {
  if (node.IsSequence()) return node[ListIndex(node, o, k)];
  if (node.IsMap()) {
    const YAML::Node& map = node;
    const YAML::Node child = map[o.path[k]];
    if (child.IsDefined() && !child.IsNull()) return child;
  } else if (!node.IsNull()) {
    Fail(o, "'" + Dotted(o, k) + "' is a value (" + yaml_internal::Describe(node) + "), not a map: it has no '" +
                o.path[k] + "'");
  }
  YAML::Node child(YAML::NodeType::Map);
  SetInMap(node, o, k, child, sources);
  return child;
}

void ApplyOverride(const YamlOverride& o, YAML::Node* root, YamlSources* sources) {
  const YAML::Node value = ParseValue(o);
  if (!root->IsDefined() || root->IsNull()) root->reset(YAML::Node(YAML::NodeType::Map));
  YAML::Node node = *root;
  const std::size_t last = o.path.size() - 1;
  for (std::size_t k = 0; k < last; ++k) node.reset(Descend(node, o, k, sources));
  if (node.IsSequence()) {
    if (sources != nullptr) sources->AddFlag(value, o.flag());
    node[ListIndex(node, o, last)] = value;
  } else if (node.IsMap() || node.IsNull()) {
    SetInMap(node, o, last, value, sources);
  } else {
    Fail(o, "'" + Dotted(o, last) + "' is a value (" + yaml_internal::Describe(node) + "), not a map: it has no '" +
                o.path[last] + "'");
  }
}

}  // namespace

bool IsNamedList(const YAML::Node& node) {
  if (!node.IsSequence() || node.size() == 0) return false;
  for (std::size_t i = 0; i < node.size(); ++i) {
    const YAML::Node& e = node[i];
    if (!e.IsMap() || !e["name"] || !e["name"].IsScalar()) return false;
  }
  return true;
}

YAML::Node MergeYaml(const YAML::Node& base, const YAML::Node& variant) { return MergeValue(base, variant); }

YamlOverride ParseOverride(const std::string& text, const std::vector<std::string>& scopes) {
  YamlOverride o;
  o.text = text;
  const std::size_t eq = text.find('=');
  if (eq == std::string::npos) {
    Fail(o, "expected <scope>.<key.path>=<value>, e.g. task.objects.drawer.joint.friction_n=2.0");
  }
  o.value = text.substr(eq + 1);
  const std::string path = text.substr(0, eq);
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const std::size_t dot = path.find('.', start);
    parts.push_back(path.substr(start, dot == std::string::npos ? std::string::npos : dot - start));
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  for (const std::string& p : parts) {
    if (p.empty()) Fail(o, "empty key in '" + path + "' (keys are separated by single dots)");
  }
  o.scope = parts.front();
  bool known = scopes.empty();
  for (const std::string& s : scopes) known = known || s == o.scope;
  if (!known) {
    Fail(o, "'" + o.scope + "' is not a config this command takes: start the path with " + Join(scopes) +
                " (e.g. " + scopes.front() + ".<key>=<value>)");
  }
  if (parts.size() < 2) Fail(o, "name a key in the " + o.scope + " config (" + o.scope + ".<key>=<value>)");
  o.path.assign(parts.begin() + 1, parts.end());
  if (o.value.empty()) Fail(o, "needs a value after '=' (parsed as YAML: 2.0, true, [0.1, 0.2], {a: 1})");
  return o;
}

void CheckOverrides(const std::vector<std::string>& texts, const std::vector<std::string>& scopes) {
  for (const std::string& t : texts) ParseOverride(t, scopes);
}

std::vector<std::string> OverridesOf(const std::vector<std::string>& texts, const std::string& scope) {
  std::vector<std::string> out;
  for (const std::string& t : texts) {
    if (t.starts_with(scope + ".")) out.push_back(t);
  }
  return out;
}

void ApplyOverrides(const std::vector<std::string>& texts, const std::string& scope, YAML::Node* root,
                    YamlSources* sources) {
  for (const std::string& t : OverridesOf(texts, scope)) ApplyOverride(ParseOverride(t, {scope}), root, sources);
}

}  // namespace difftop
