#pragma once
/// Weight initialization from an explicit Rng (no global random state). All write a column-major
/// rows x cols matrix (a weight of logical shape (rows, cols), see core/nn/layer.h).

#include "core/nn/layer.h"

namespace difftop::nn {

/// Kaiming (He) uniform: U(-b, b) with b = gain * sqrt(3 / fan_in).
template <class T>
void KaimingUniform(Index rows, Index cols, Index fan_in, double gain, Rng* rng, T* w);
/// Kaiming (He) normal: N(0, s^2) with s = gain / sqrt(fan_in).
template <class T>
void KaimingNormal(Index rows, Index cols, Index fan_in, double gain, Rng* rng, T* w);
/// gain * Q with Q orthogonal (torch.nn.init.orthogonal_): the thin Q of a Householder QR of a
/// max(rows, cols) x min(rows, cols) standard Gaussian matrix, columns multiplied by the signs of R's
/// diagonal (so Q is Haar-distributed), transposed when rows < cols. Then W^T W = gain^2 I when
/// rows >= cols, W W^T = gain^2 I otherwise.
template <class T>
void Orthogonal(Index rows, Index cols, double gain, Rng* rng, T* w);
/// Fills a weight per `spec` (kZero writes zeros).
template <class T>
void InitializeWeight(const InitSpec& spec, Index rows, Index cols, Index fan_in, Rng* rng, T* w);

}  // namespace difftop::nn
