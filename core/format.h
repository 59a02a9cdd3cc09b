#pragma once
/// Text of numbers, durations and lists for everything difftop prints or writes for people (tables,
/// timing reports, progress lines, evaluation summaries, error messages). One formatter per kind of
/// number, so the same value reads the same everywhere.
///
///   FormatFixed(0.91666, 2)      // "0.92"
///   FormatFixed(-0.0001, 3)      // "0.000" (never "-0.000")
///   FormatFixed(NaN, 3)          // "-"     (not measured)
///   FormatShortest(0.1)          // "0.1"   (reads back to the same double)
///   FormatDuration(187.0)        // "3m07s"
///   FormatSeconds(4.25)          // "4.2s"  (tenths below 10 s, else FormatDuration)
///   FormatSuccess(11, 12)        // "0.92 [0.65, 0.99]" (rate and 95% Wilson interval)
///   Join({"bc", "ibc"})          // "bc, ibc"
///
/// None of these is used for data files: JSON numbers are written by core/json_io.h.

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace difftop {

/// The value of what was not measured (a metric of an episode that failed at reset, the mean of no
/// values): FormatFixed prints it as "-", and core/json_io.h writes it as null.
inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// `x` with `digits` decimals ("%.*f"). A non-finite x (NaN: not measured) prints as "-"; a value that
/// rounds to zero prints without a sign ("0.000", not "-0.000").
std::string FormatFixed(double x, int digits);

/// The shortest decimal text that reads back to the same double: plain for 1e-4 <= |x| < 1e15 and 0
/// ("0.1", "100000"), scientific otherwise ("1e-07", "6.02214076e+23"); "nan", "inf" or "-inf" for
/// non-finite values.
std::string FormatShortest(double x);

/// `x` with `digits` significant digits ("%.*g": "0.03125", "1.235e+04").
std::string FormatSignificant(double x, int digits);

/// Whole seconds as "42s", "3m07s", "1h02m" (rounded); "?" for a negative or non-finite value.
std::string FormatDuration(double seconds);

/// Tenths of a second below 10 s ("4.2s"), else FormatDuration ("?" for a non-finite value).
std::string FormatSeconds(double seconds);

/// "0.92 [0.65, 0.99]": the success rate successes / trials (0 without trials) and its 95% Wilson
/// interval (core/stats.h), two decimals each. std::invalid_argument unless 0 <= successes <= trials.
std::string FormatSuccess(int64_t successes, int64_t trials);

/// The items separated by `separator`: Join({"a", "b"}) is "a, b"; Join({}) is "".
std::string Join(const std::vector<std::string>& items, const std::string& separator = ", ");
/// The first line of `s`, with " ..." when more lines follow (one-line summaries of multi-line errors).
std::string FirstLine(const std::string& s);

}  // namespace difftop
