#pragma once
/// Summary statistics for reported results (design.md: every success rate comes with a 95% interval).

#include <cstdint>
#include <vector>

namespace difftop {

/// A two-sided confidence interval [lo, hi].
struct Interval {
  double lo = 0.0;
  double hi = 1.0;
};

/// The Wilson score interval of a binomial proportion with `successes` out of `trials` (Wilson 1927):
///   centre = (p + z^2 / 2n) / (1 + z^2 / n),  half = z sqrt(p (1 - p) / n + z^2 / 4n^2) / (1 + z^2 / n),
/// p = successes / n. z = 1.959963984540054 gives the 95% interval. Unlike the normal approximation it
/// stays inside [0, 1] and is not degenerate at 0 or n successes (e.g. 0/50 gives [0, 0.0713]).
/// trials = 0 gives [0, 1]. Throws std::invalid_argument unless 0 <= successes <= trials.
Interval WilsonInterval(int64_t successes, int64_t trials, double z = 1.959963984540054);

/// Arithmetic mean; NaN for an empty vector (nothing was measured).
double Mean(const std::vector<double>& values);

}  // namespace difftop
