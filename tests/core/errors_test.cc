#include "core/errors.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace difftop {
namespace {

TEST(Errors, MessageStartsWithLocation) {
  const ConfigError e({"tasks/configs/push_t.yaml", 7, 3}, "unknown key 'max_step' in task");
  EXPECT_STREQ(e.what(), "tasks/configs/push_t.yaml:7:3: unknown key 'max_step' in task");
  EXPECT_EQ(e.message(), "unknown key 'max_step' in task");
  EXPECT_EQ(e.where().line, 7);
}

// Only real places are printed: no ":0:0" for a whole (binary) file or a command-line flag.
TEST(Errors, LocationsPrintOnlyTheKnownParts) {
  const DataError file({"demos.h5"}, "/data/demo_3/actions: missing dataset");
  EXPECT_STREQ(file.what(), "demos.h5: /data/demo_3/actions: missing dataset");
  EXPECT_EQ(file.where().line, 0);
  const DataError line({"episodes.jsonl", 3}, "not an episode record: key 'seed' not found");
  EXPECT_STREQ(line.what(), "episodes.jsonl:3: not an episode record: key 'seed' not found");
  const ConfigError flag({"--workers"}, "must be >= 1");
  EXPECT_STREQ(flag.what(), "--workers: must be >= 1");
  EXPECT_EQ((SourceLocation{"a.yaml", 2, 5}).ToString(), "a.yaml:2:5");
  EXPECT_EQ((SourceLocation{"a.yaml", 0, 5}).ToString(), "a.yaml");
}

TEST(ErrorsDeathTest, CheckAbortsWithFileAndLine) {
  EXPECT_DEATH(DIFFTOP_CHECK_MSG(1 + 1 == 3, "arithmetic"), "errors_test.cc:[0-9]+: check failed: 1 \\+ 1 == 3: arithmetic");
}

}  // namespace
}  // namespace difftop
