// core/format.h: the exact text of every formatter, including not-measured values and the edges where
// the formats switch (10 s, 1 min, 1 h; plain and scientific notation).
#include "core/format.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <charconv>
#include <limits>
#include <stdexcept>

namespace difftop {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

TEST(Format, FixedPrintsNotMeasuredAsADashAndNeverANegativeZero) {
  EXPECT_EQ(FormatFixed(0.91666, 2), "0.92");
  EXPECT_EQ(FormatFixed(2.0, 0), "2");
  EXPECT_EQ(FormatFixed(-1.25, 1), "-1.2");  // round half to even: 1.25 is exact in binary
  EXPECT_EQ(FormatFixed(-0.4, 0), "0");
  EXPECT_EQ(FormatFixed(-0.0001, 3), "0.000");
  EXPECT_EQ(FormatFixed(-0.0, 2), "0.00");
  EXPECT_EQ(FormatFixed(-0.001, 3), "-0.001");
  EXPECT_EQ(FormatFixed(kNaN, 3), "-");
  EXPECT_EQ(FormatFixed(kInf, 3), "-");
  EXPECT_EQ(FormatFixed(-kInf, 1), "-");
}

TEST(Format, ShortestReadsBackToTheSameDouble) {
  EXPECT_EQ(FormatShortest(0.1), "0.1");
  EXPECT_EQ(FormatShortest(100000.0), "100000");
  EXPECT_EQ(FormatShortest(0.0), "0");
  EXPECT_EQ(FormatShortest(0.0001), "0.0001");
  EXPECT_EQ(FormatShortest(0.00001), "1e-05");
  EXPECT_EQ(FormatShortest(1e15), "1e+15");
  EXPECT_EQ(FormatShortest(-2.5), "-2.5");
  for (double x : {0.1 + 0.2, 1.0 / 3.0, 6.02214076e23, 1e-300, 123456.789, -7.0}) {
    const std::string text = FormatShortest(x);
    double back = 0.0;
    std::from_chars(text.data(), text.data() + text.size(), back);
    EXPECT_EQ(back, x) << text;
  }
}

TEST(Format, SignificantDigits) {
  EXPECT_EQ(FormatSignificant(0.0312345, 4), "0.03123");
  EXPECT_EQ(FormatSignificant(12346.0, 4), "1.235e+04");
  EXPECT_EQ(FormatSignificant(2.0, 4), "2");
}

TEST(Format, DurationsInWholeSecondsMinutesAndHours) {
  EXPECT_EQ(FormatDuration(0.0), "0s");
  EXPECT_EQ(FormatDuration(41.6), "42s");
  EXPECT_EQ(FormatDuration(59.4), "59s");
  EXPECT_EQ(FormatDuration(60.0), "1m00s");
  EXPECT_EQ(FormatDuration(187.0), "3m07s");
  EXPECT_EQ(FormatDuration(3725.0), "1h02m");
  EXPECT_EQ(FormatDuration(-1.0), "?");
  EXPECT_EQ(FormatDuration(kNaN), "?");
  EXPECT_EQ(FormatSeconds(4.26), "4.3s");
  EXPECT_EQ(FormatSeconds(0.0), "0.0s");
  EXPECT_EQ(FormatSeconds(12.4), "12s");
  EXPECT_EQ(FormatSeconds(187.0), "3m07s");
  EXPECT_EQ(FormatSeconds(kNaN), "?");
}

TEST(Format, SuccessIsTheRateWithItsWilsonInterval) {
  EXPECT_EQ(FormatSuccess(11, 12), "0.92 [0.65, 0.99]");
  EXPECT_EQ(FormatSuccess(0, 20), "0.00 [0.00, 0.16]");
  EXPECT_EQ(FormatSuccess(20, 20), "1.00 [0.84, 1.00]");
  EXPECT_EQ(FormatSuccess(0, 0), "0.00 [0.00, 1.00]");
  EXPECT_THROW(FormatSuccess(3, 2), std::invalid_argument);
}

TEST(Format, JoinSeparatesTheItems) {
  EXPECT_EQ(Join({"bc", "ibc", "diffusion"}), "bc, ibc, diffusion");
  EXPECT_EQ(Join({"a", "b"}, " -> "), "a -> b");
  EXPECT_EQ(Join({"only"}), "only");
  EXPECT_EQ(Join({}), "");
}

}  // namespace
}  // namespace difftop
