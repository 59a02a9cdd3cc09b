#pragma once
/// A small command-line parser: `difftop <command> [--option value] [--flag] [positional]`.
/// Every command declares its options with help text, so `difftop <command> --help` documents them all.
/// Errors are ConfigErrors located at the flag or argument they are about, never at a made-up file
/// position: "--workers: expected an integer, found 'two'", "--task: missing required option <t> (...)",
/// "<file.h5>: missing argument", "--seeed: unknown option (valid: ...)". `difftop` prints them after the
/// command: "difftop bench: --workers: expected an integer, found 'two'".

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace difftop {

struct OptionSpec {
  std::string name;        // without dashes: "task"
  std::string value_name;  // "<name>"; empty for a flag
  std::string help;
  std::string default_value;  // shown in --help; empty: none
  bool required = false;
  bool repeatable = false;  // may be given several times (ParsedArgs::GetAll); get() returns the last
};

struct CommandSpec {
  std::string name;
  std::string summary;      // one line
  std::string description;  // paragraph(s) for --help
  std::vector<OptionSpec> options;
  std::vector<std::string> positionals;  // names, e.g. {"file.h5"}; all required
};

class ParsedArgs {
 public:
  bool has(const std::string& name) const { return values_.count(name) > 0; }
  /// The option's value, its declared default, or "" when it has neither.
  std::string get(const std::string& name) const;
  int GetInt(const std::string& name) const;
  int64_t GetInt64(const std::string& name) const;
  double GetDouble(const std::string& name) const;
  bool flag(const std::string& name) const { return has(name); }
  /// Every value of a repeatable option, in command-line order (empty when not given).
  std::vector<std::string> GetAll(const std::string& name) const;
  const std::vector<std::string>& positionals() const { return positionals_; }

 private:
  friend ParsedArgs ParseArgs(const CommandSpec& spec, const std::vector<std::string>& args);
  const CommandSpec* spec_ = nullptr;
  std::map<std::string, std::string> values_;
  std::map<std::string, std::vector<std::string>> repeated_;
  std::vector<std::string> positionals_;
};

/// Parses `args` (the arguments after the command name). Throws ConfigError on unknown options (listing
/// the valid ones), a missing value, a missing required option or positional.
ParsedArgs ParseArgs(const CommandSpec& spec, const std::vector<std::string>& args);

/// The --help text of a command.
std::string CommandHelp(const CommandSpec& spec);

/// The repeatable `--set <scope>.<key.path>=<value>` option (core/yaml_merge.h) of the commands that take a
/// task or policy config; `scopes` names what the command takes, e.g. "task.* or policy.*".
OptionSpec SetOption(const std::string& scopes, const std::string& more = "");
/// The command's --set values, each checked against `scopes` ("task", "policy"): ConfigError at the flag.
std::vector<std::string> SetValues(const ParsedArgs& args, const std::vector<std::string>& scopes);

/// The --threads option of the commands that train or evaluate: the compute threads of the process
/// (core/parallel.h); results are bit-identical for every value. `default_text` is shown in --help.
OptionSpec ThreadsOption(const std::string& default_text);
/// --threads when given (1..64, else ConfigError at the flag), else `default_threads`; applied with
/// SetComputeThreads and returned.
int ApplyThreads(const ParsedArgs& args, int default_threads);

/// Comma-separated list -> items ("rgb,state" -> {"rgb", "state"}).
std::vector<std::string> SplitList(const std::string& s);

}  // namespace difftop
