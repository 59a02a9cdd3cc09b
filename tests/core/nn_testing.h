#pragma once
// Finite-difference checks of whole difftop networks (double precision), shared by the nn_*_test.cc
// files: every derivative a Sequential offers (Backward, Tangent, TangentBackward) against the
// finite-difference checker of core/numdiff.h (central differences, step cbrt(eps) * max(1, |x|);
// errors max |analytic - fd| relative to the largest |fd| entry, at least 1).

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>

#include "core/nn/sequential.h"
#include "core/numdiff.h"
#include "core/rng.h"

namespace difftop::nn::testing {

/// rows x cols with entries uniform in +-[min_abs, 1] (min_abs > 0 keeps points off kinks at 0).
Eigen::MatrixXd RandomMatrix(Index rows, Index cols, Rng* rng, double min_abs = 0.0);

struct FdOptions {
  /// Tangent columns per primal column for the JVP check.
  Index k = 1;
  /// Forward in training mode, each evaluation with a fresh Rng(dropout_seed) (the same mask).
  bool training = false;
  uint64_t dropout_seed = 99;
  /// Randomize the parameters uniformly in [-1, 1] before checking (LayerNorm gains, biases, ...).
  bool randomize_parameters = true;
};

/// Every derivative of `net` at X against finite differences; nullopt where not applicable.
struct FdErrors {
  numdiff::Comparison input_gradient;                     // Backward's dX vs FD of <R, F(X)>
  std::optional<numdiff::Comparison> parameter_gradient;  // Backward's grad vs FD over every parameter
  numdiff::Comparison tangent;                            // Tangent (K columns) vs directional FD
  // TangentBackward (when net.supports_tangent_backward()): S = <Ybar, Y> + <Ydotbar, Ydot>.
  std::optional<numdiff::Comparison> tb_input;      // Xbar
  std::optional<numdiff::Comparison> tb_tangent;    // Xdotbar
  std::optional<numdiff::Comparison> tb_parameter;  // parameter gradient of S
  std::optional<double> tb_zero_ybar;               // empty Ybar vs explicit zeros (should be 0)
  std::string ToString() const;
};

/// Runs all checks; TangentBackward ones only if net.supports_tangent_backward().
FdErrors CheckDerivatives(Sequential<double>* net, const Eigen::MatrixXd& X, uint64_t seed,
                          const FdOptions& options = {});

/// EXPECTs every applicable error below `tol`.
void ExpectDerivativesMatch(Sequential<double>* net, const Eigen::MatrixXd& X, uint64_t seed,
                            double tol = 1e-6, const FdOptions& options = {});

}  // namespace difftop::nn::testing
