// apps/cli.h: parsing options, flags and positionals, and errors located at the flag or argument they are
// about (never at a made-up file position such as "command line:1:3" or "--workers:0:0").
#include "apps/cli.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/errors.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
using ::testing::StartsWith;

CommandSpec Spec() {
  CommandSpec spec;
  spec.name = "bench";
  spec.options = {{"suite", "<name>", "suite to run", "quick", true},
                  {"workers", "<n>", "worker processes", "2"},
                  {"scale", "<x>", "a number", ""},
                  {"resume", "", "keep finished cells", ""}};
  spec.positionals = {"dir"};
  return spec;
}

std::string ErrorOf(const std::vector<std::string>& args, const std::string& get_int = "") {
  const CommandSpec spec = Spec();
  try {
    const ParsedArgs parsed = ParseArgs(spec, args);
    if (!get_int.empty()) parsed.GetInt(get_int);
    if (parsed.has("scale")) parsed.GetDouble("scale");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(Cli, ParsesOptionsFlagsAndPositionals) {
  const CommandSpec spec = Spec();
  const ParsedArgs a =
      ParseArgs(spec, {"out", "--suite", "tiny", "--workers=3", "--resume", "--scale", "0.5"});
  EXPECT_EQ(a.get("suite"), "tiny");
  EXPECT_EQ(a.GetInt("workers"), 3);
  EXPECT_EQ(a.GetDouble("scale"), 0.5);
  EXPECT_TRUE(a.flag("resume"));
  EXPECT_EQ(a.positionals(), std::vector<std::string>{"out"});
  const ParsedArgs d = ParseArgs(spec, {"--suite", "quick", "out"});
  EXPECT_FALSE(d.has("workers"));
  EXPECT_EQ(d.GetInt64("workers"), 2);  // the declared default
  EXPECT_FALSE(d.flag("resume"));
  EXPECT_EQ(SplitList("rgb, state,,pointcloud"), (std::vector<std::string>{"rgb", "state", "pointcloud"}));
}

TEST(Cli, ErrorsNameTheFlagOrTheArgument) {
  EXPECT_EQ(ErrorOf({"out", "--suite", "q", "--workers", "two"}, "workers"),
            "--workers: expected an integer, found 'two'");
  EXPECT_EQ(ErrorOf({"out", "--suite", "q", "--scale", "1x"}), "--scale: expected a number, found '1x'");
  EXPECT_EQ(
      ErrorOf({"out", "--suite", "q", "--seeed", "1"}),
      "--seeed: unknown option (valid: --suite, --workers, --scale, --resume; see difftop bench --help)");
  EXPECT_EQ(ErrorOf({"out", "--suite"}), "--suite: needs a value <name>");
  EXPECT_EQ(ErrorOf({"out"}), "--suite: missing required option <name> (suite to run)");
  EXPECT_EQ(ErrorOf({"--suite", "q"}), "<dir>: missing argument");
  EXPECT_EQ(ErrorOf({"--suite", "q", "out", "extra"}),
            "extra: unexpected argument (difftop bench takes <dir>)");
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"out", "--suite"}, std::vector<std::string>{"--suite", "q"},
        std::vector<std::string>{"out", "--bogus"}}) {
    EXPECT_THAT(ErrorOf(args), Not(HasSubstr(":0")));
    EXPECT_THAT(ErrorOf(args), Not(HasSubstr("command line")));
  }
}

TEST(Cli, HelpListsEveryOptionWithItsDefault) {
  const std::string help = CommandHelp(Spec());
  EXPECT_THAT(help, StartsWith("usage: difftop bench <dir> --suite <name> [--workers <n>]"));
  EXPECT_THAT(help, HasSubstr("--workers <n>"));
  EXPECT_THAT(help, HasSubstr("worker processes (default: 2)"));
  EXPECT_THAT(help, HasSubstr("--help"));
}

}  // namespace
}  // namespace difftop
