#pragma once
// Test helpers for the encoders (tests/perception/*encoder*_test.cc): observation dims and random
// batches, and the finite-difference check of an encoder's Backward (core/numdiff.h, double precision).

#include <cstdint>
#include <string>
#include <vector>

#include "core/numdiff.h"
#include "perception/encoders.h"
#include "tests/core/scratch_dir_testing.h"  // ErrorOf

namespace difftop::testing {

/// Small networks for finite differences: latent_dim 5, state {7, 6}, image 11 x 11 with 3 channels,
/// kernels {3, 3}, strides {2, 1}, shift pad 2, pointnet {4, 6}.
EncoderConfig SmallConfig();

ObsDims Dims(int proprio_dim, int state_dim, std::vector<CameraDims> cameras, int point_rows, int num_points);

/// proprio and state uniform in [-1, 1], points in [-0.3, 0.3], random bytes for every image.
ObsBatchT<double> RandomBatch(const ObsDims& dims, int batch_size, int n_obs, Rng* rng);

/// Every parameter uniform in [-scale, scale].
void RandomizeParameters(Encoder<double>* enc, Rng* rng, double scale = 0.5);

/// Backward against finite differences of S = <R, Encode(obs)> (R uniform in [-1, 1] from `seed`), for
/// the parameters and every continuous input the dims carry (proprio always; state, points when
/// present). Training mode draws the same augmentation in every evaluation (a fresh Rng(seed + 1)).
struct EncoderFdErrors {
  numdiff::Comparison parameters, proprio, state, points;
};
EncoderFdErrors CheckEncoderGradients(Encoder<double>* enc, ObsBatchT<double> obs, bool training,
                                      uint64_t seed);

}  // namespace difftop::testing
