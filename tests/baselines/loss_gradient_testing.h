#pragma once
// A finite-difference check of a TrainableModel's Loss gradient (float models): directional derivatives
// (core/numdiff.h, a fixed step for float) along the normalized gradient and along random unit directions.

#include <cstdint>

#include "learning/trainer.h"

namespace difftop::testing {

/// EXPECTs grad . v to match (L(theta + h v) - L(theta - h v)) / 2h, h = 3e-3, for v = grad / |grad| and
/// `random_directions` random unit vectors, within 3% of max(|fd|, |grad| / sqrt(n)) (the typical size of a
/// random directional derivative), evaluation mode. Restores the parameters.
void ExpectLossGradientMatches(TrainableModel* model, const DemoBatch& batch, uint64_t seed,
                               int random_directions = 3);

}  // namespace difftop::testing
