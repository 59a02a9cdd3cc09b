// core/progress.h: the lines the bar prints off a terminal (every 10% and the final line), including a
// count that passes its total (an RL run finishes the episode it is in), which once threw
// std::length_error from the bar's string and lost the run's final evaluation.
#include "core/progress.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

namespace difftop {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

TEST(ProgressBar, PrintsDecilesAndAFinalLineOffATerminal) {
  testing::internal::CaptureStderr();
  {
    ProgressBar bar("demos lift_cube", 10);
    for (int i = 1; i <= 10; ++i) bar.Update(i, "kept " + std::to_string(i));
    bar.Finish("done");
  }
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_THAT(err, HasSubstr("demos lift_cube [############............] 5/10 ETA"));
  EXPECT_THAT(err, HasSubstr("demos lift_cube [########################] 10/10 in "));
  EXPECT_THAT(err, HasSubstr("  done\n"));
}

TEST(ProgressBar, ACountPastTheTotalDrawsAFullBarWithoutAnEta) {
  testing::internal::CaptureStderr();
  {
    ProgressBar bar("rl reach tdmpc (state)", 10);
    bar.Update(3);
    bar.Update(40, "return 12.0");
    bar.Finish();
  }
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_THAT(err, HasSubstr("[########################] 40/10 in "));
  EXPECT_THAT(err, HasSubstr("return 12.0"));
  EXPECT_THAT(err, Not(HasSubstr("40/10 ETA")));
}

TEST(ProgressBar, ANegativeOrZeroTotalStillPrints) {
  testing::internal::CaptureStderr();
  {
    ProgressBar zero("empty", 0);
    zero.Finish();
    ProgressBar negative("odd", 5);
    negative.Update(-2);
    negative.Finish();
  }
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_THAT(err, HasSubstr("empty [########################] 0/0 in "));
  EXPECT_THAT(err, HasSubstr("odd [........................] -2/5 in "));
}

}  // namespace
}  // namespace difftop
