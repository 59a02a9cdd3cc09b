#pragma once
// Finite-difference checks for difftop networks (double precision), shared by the nn_*_test.cc files.
// Central differences with step h = cbrt(eps) * max(1, |x|); errors are max |analytic - fd| relative to
// the largest |fd| entry (at least 1).

#include <Eigen/Core>
#include <cstdint>
#include <string>

#include "core/nn/sequential.h"
#include "core/rng.h"

namespace difftop::nn::testing {

/// rows x cols with entries uniform in +-[min_abs, 1] (min_abs > 0 keeps points off kinks at 0).
Eigen::MatrixXd RandomMatrix(Index rows, Index cols, Rng* rng, double min_abs = 0.0);

/// Relative error of `actual` against `expected` (max abs difference / max(1, max |expected|)).
double RelativeError(const Eigen::MatrixXd& actual, const Eigen::MatrixXd& expected);

struct FdOptions {
  /// Tangent columns per primal column for the JVP check.
  Index k = 1;
  /// Forward in training mode, each evaluation with a fresh Rng(dropout_seed) (the same mask).
  bool training = false;
  uint64_t dropout_seed = 99;
  /// Randomize the parameters uniformly in [-1, 1] before checking (LayerNorm gains, biases, ...).
  bool randomize_parameters = true;
};

/// Errors of every derivative of `net` at X (all relative, see above); -1 where not applicable.
struct FdErrors {
  double input_gradient = -1;      // Backward's dX vs FD of <R, F(X)>
  double parameter_gradient = -1;  // Backward's grad vs FD over every parameter
  double tangent = -1;             // Tangent (K columns) vs directional FD of Forward
  double tb_input = -1;            // TangentBackward Xbar vs FD of S = <Ybar, Y> + <Ydotbar, Ydot>
  double tb_tangent = -1;          // Xdotbar
  double tb_parameter = -1;        // parameter gradient of S
  double tb_zero_ybar = -1;        // empty Ybar vs explicit zeros (should be 0)
  std::string ToString() const;
};

/// Runs all checks; TangentBackward ones only if net.supports_tangent_backward().
FdErrors CheckDerivatives(Sequential<double>* net, const Eigen::MatrixXd& X, uint64_t seed,
                          const FdOptions& options = {});

/// EXPECTs every applicable error below `tol`.
void ExpectDerivativesMatch(Sequential<double>* net, const Eigen::MatrixXd& X, uint64_t seed,
                            double tol = 1e-6, const FdOptions& options = {});

}  // namespace difftop::nn::testing
