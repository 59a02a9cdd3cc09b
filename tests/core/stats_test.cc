// core/stats.h: the Wilson interval against reference values (the closed form evaluated in Python).
#include "core/stats.h"

#include <gtest/gtest.h>

#include <cmath>

namespace difftop {
namespace {

TEST(Stats, WilsonIntervalMatchesReferenceValues) {
  // 41 / 50: p = 0.82.
  Interval i = WilsonInterval(41, 50);
  EXPECT_NEAR(i.lo, 0.692039, 1e-6);
  EXPECT_NEAR(i.hi, 0.902298, 1e-6);
  // 0 / 50 and 50 / 50: exact ends, the other end at 0.0713.
  i = WilsonInterval(0, 50);
  EXPECT_EQ(i.lo, 0.0);
  EXPECT_NEAR(i.hi, 0.071348, 1e-5);
  i = WilsonInterval(50, 50);
  EXPECT_EQ(i.hi, 1.0);
  EXPECT_NEAR(i.lo, 1.0 - 0.071348, 1e-5);
  // 5 / 10 is symmetric about 0.5.
  i = WilsonInterval(5, 10);
  EXPECT_NEAR(i.lo + i.hi, 1.0, 1e-12);
  EXPECT_NEAR(i.lo, 0.236593, 1e-5);
  // No trials: the whole range.
  i = WilsonInterval(0, 0);
  EXPECT_EQ(i.lo, 0.0);
  EXPECT_EQ(i.hi, 1.0);
  EXPECT_THROW(WilsonInterval(3, 2), std::invalid_argument);
  EXPECT_THROW(WilsonInterval(-1, 2), std::invalid_argument);
}

TEST(Stats, IntervalNarrowsWithMoreTrials) {
  const Interval a = WilsonInterval(8, 10), b = WilsonInterval(80, 100);
  EXPECT_LT(b.hi - b.lo, a.hi - a.lo);
  EXPECT_LT(a.lo, 0.8);
  EXPECT_GT(a.hi, 0.8);
}

TEST(Stats, MeanIsNanWhenEmpty) {
  EXPECT_DOUBLE_EQ(Mean({1.0, 2.0, 4.5}), 2.5);
  EXPECT_TRUE(std::isnan(Mean({})));
}

}  // namespace
}  // namespace difftop
