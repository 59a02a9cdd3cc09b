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
  const DataError d({"demos.h5", 0, 0}, "data/demo_3/actions: missing dataset");
  EXPECT_STREQ(d.what(), "demos.h5:0:0: data/demo_3/actions: missing dataset");
}

TEST(ErrorsDeathTest, CheckAbortsWithFileAndLine) {
  EXPECT_DEATH(DIFFTOP_CHECK_MSG(1 + 1 == 3, "arithmetic"), "errors_test.cc:[0-9]+: check failed: 1 \\+ 1 == 3: arithmetic");
}

}  // namespace
}  // namespace difftop
