#include "apps/cli.h"

#include <sstream>

#include "core/errors.h"
#include "core/format.h"
#include "core/parallel.h"
#include "core/yaml_merge.h"

namespace difftop {
namespace {

// Errors are located at the flag ("--workers") or the argument they are about. Main() prefixes the
// command ("difftop bench: --workers: expected an integer, found 'two'").
SourceLocation Flag(const std::string& name) { return {"--" + name}; }

const OptionSpec* Find(const CommandSpec& spec, const std::string& name) {
  for (const OptionSpec& o : spec.options) {
    if (o.name == name) return &o;
  }
  return nullptr;
}

std::string ValidOptions(const CommandSpec& spec) {
  std::string s;
  for (const OptionSpec& o : spec.options) s += (s.empty() ? "--" : ", --") + o.name;
  return s.empty() ? "none" : s;
}

}  // namespace

std::string ParsedArgs::get(const std::string& name) const {
  auto it = values_.find(name);
  if (it != values_.end()) return it->second;
  if (spec_ != nullptr) {
    if (const OptionSpec* o = Find(*spec_, name)) return o->default_value;
  }
  return "";
}

std::vector<std::string> ParsedArgs::GetAll(const std::string& name) const {
  auto it = repeated_.find(name);
  return it == repeated_.end() ? std::vector<std::string>{} : it->second;
}

int64_t ParsedArgs::GetInt64(const std::string& name) const {
  const std::string v = get(name);
  std::size_t used = 0;
  int64_t x = 0;
  try {
    x = std::stoll(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (v.empty() || used != v.size()) throw ConfigError(Flag(name), "expected an integer, found '" + v + "'");
  return x;
}

int ParsedArgs::GetInt(const std::string& name) const { return static_cast<int>(GetInt64(name)); }

double ParsedArgs::GetDouble(const std::string& name) const {
  const std::string v = get(name);
  std::size_t used = 0;
  double x = 0;
  try {
    x = std::stod(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (v.empty() || used != v.size()) throw ConfigError(Flag(name), "expected a number, found '" + v + "'");
  return x;
}

ParsedArgs ParseArgs(const CommandSpec& spec, const std::vector<std::string>& args) {
  ParsedArgs out;
  out.spec_ = &spec;
  for (int i = 0; i < static_cast<int>(args.size()); ++i) {
    const std::string& a = args[i];
    if (a.rfind("--", 0) == 0) {
      std::string name = a.substr(2);
      std::string value;
      bool inline_value = false;
      if (const std::size_t eq = name.find('='); eq != std::string::npos) {
        value = name.substr(eq + 1);
        name = name.substr(0, eq);
        inline_value = true;
      }
      const OptionSpec* o = Find(spec, name);
      if (o == nullptr) {
        throw ConfigError(Flag(name), "unknown option (valid: " + ValidOptions(spec) + "; see difftop " +
                                          spec.name + " --help)");
      }
      if (!o->value_name.empty() && !inline_value) {
        if (i + 1 >= static_cast<int>(args.size())) {
          throw ConfigError(Flag(name), "needs a value " + o->value_name);
        }
        value = args[++i];
      }
      out.values_[name] = value;
      if (o->repeatable) out.repeated_[name].push_back(value);
    } else {
      out.positionals_.push_back(a);
    }
  }
  for (const OptionSpec& o : spec.options) {
    if (o.required && !out.has(o.name)) {
      throw ConfigError(Flag(o.name), "missing required option " + o.value_name + " (" + o.help + ")");
    }
  }
  if (out.positionals_.size() < spec.positionals.size()) {
    throw ConfigError({"<" + spec.positionals[out.positionals_.size()] + ">"}, "missing argument");
  }
  if (out.positionals_.size() > spec.positionals.size()) {
    std::vector<std::string> expected;
    for (const std::string& p : spec.positionals) expected.push_back("<" + p + ">");
    throw ConfigError({out.positionals_[spec.positionals.size()]},
                      "unexpected argument (difftop " + spec.name + " takes " +
                          (expected.empty() ? std::string("options only") : Join(expected)) + ")");
  }
  return out;
}

std::string CommandHelp(const CommandSpec& spec) {
  std::ostringstream out;
  out << "usage: difftop " << spec.name;
  for (const std::string& p : spec.positionals) out << " <" << p << ">";
  for (const OptionSpec& o : spec.options) {
    std::string item = "--" + o.name + (o.value_name.empty() ? "" : " " + o.value_name);
    out << " " << (o.required ? item : "[" + item + "]");
  }
  out << "\n\n" << spec.summary << "\n";
  if (!spec.description.empty()) out << "\n" << spec.description << "\n";
  if (!spec.options.empty()) out << "\noptions:\n";
  for (const OptionSpec& o : spec.options) {
    std::string item = "  --" + o.name + (o.value_name.empty() ? "" : " " + o.value_name);
    if (item.size() < 28) item += std::string(28 - item.size(), ' ');
    out << item << " " << o.help;
    if (!o.default_value.empty()) out << " (default: " << o.default_value << ")";
    if (o.repeatable) out << " (repeatable)";
    out << "\n";
  }
  out << "  --help                     show this help\n";
  return out.str();
}

OptionSpec SetOption(const std::string& scopes, const std::string& more) {
  OptionSpec o;
  o.name = "set";
  o.value_name = "<key.path=value>";
  o.help = "override a config value before it is checked: " + scopes +
           ", dotted keys, lists of named maps indexed by name (task.objects.drawer.joint.friction_n=6.0), "
           "the value parsed as YAML ([0.1, 0.2] for a list); recorded in the resolved config" +
           (more.empty() ? "" : "; " + more);
  o.repeatable = true;
  return o;
}

std::vector<std::string> SetValues(const ParsedArgs& args, const std::vector<std::string>& scopes) {
  const std::vector<std::string> sets = args.GetAll("set");
  CheckOverrides(sets, scopes);
  return sets;
}

OptionSpec ThreadsOption(const std::string& default_text) {
  return {"threads", "<n>",
          "compute threads of the training and evaluation math (1-64); results are bit-identical for any "
          "value",
          default_text};
}

int ApplyThreads(const ParsedArgs& args, int default_threads) {
  const int threads = args.has("threads") ? args.GetInt("threads") : default_threads;
  if (threads < 1 || threads > 64) {
    throw ConfigError({"--threads"}, "must be in [1, 64] (compute threads), got " + std::to_string(threads));
  }
  SetComputeThreads(threads);
  return threads;
}

std::vector<std::string> SplitList(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == ',') {
      if (!cur.empty()) out.push_back(cur);
      cur.clear();
    } else if (c != ' ') {
      cur += c;
    }
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

}  // namespace difftop
