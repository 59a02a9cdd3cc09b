#include "core/format.h"

#include <charconv>
#include <cmath>
#include <cstdio>

#include "core/stats.h"

namespace difftop {

std::string FormatFixed(double x, int digits) {
  if (!std::isfinite(x)) return "-";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, x);
  std::string s = buf;
  if (s[0] == '-' && s.find_first_not_of("-0.") == std::string::npos) s.erase(0, 1);
  return s;
}

std::string FormatShortest(double x) {
  char buf[400];
  const double a = std::abs(x);
  const bool plain = a == 0.0 || (a >= 1e-4 && a < 1e15);
  const auto r = std::to_chars(buf, buf + sizeof(buf), x,
                               plain ? std::chars_format::fixed : std::chars_format::scientific);
  return std::string(buf, r.ptr);
}

std::string FormatSignificant(double x, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*g", digits, x);
  return buf;
}

std::string FormatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  char buf[32];
  const long t = std::lround(seconds);
  if (t < 60) {
    std::snprintf(buf, sizeof(buf), "%lds", t);
  } else if (t < 3600) {
    std::snprintf(buf, sizeof(buf), "%ldm%02lds", t / 60, t % 60);
  } else {
    std::snprintf(buf, sizeof(buf), "%ldh%02ldm", t / 3600, (t % 3600) / 60);
  }
  return buf;
}

std::string FormatSeconds(double seconds) {
  if (std::isfinite(seconds) && seconds < 10.0) return FormatFixed(seconds, 1) + "s";
  return FormatDuration(seconds);
}

std::string FormatSuccess(int64_t successes, int64_t trials) {
  const Interval ci = WilsonInterval(successes, trials);
  const double rate = trials > 0 ? static_cast<double>(successes) / static_cast<double>(trials) : 0.0;
  return FormatFixed(rate, 2) + " [" + FormatFixed(ci.lo, 2) + ", " + FormatFixed(ci.hi, 2) + "]";
}

std::string Join(const std::vector<std::string>& items, const std::string& separator) {
  std::string s;
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (i > 0) s += separator;
    s += items[i];
  }
  return s;
}

std::string FirstLine(const std::string& s) {
  const std::size_t n = s.find('\n');
  return n == std::string::npos ? s : s.substr(0, n) + " ...";
}

}  // namespace difftop
