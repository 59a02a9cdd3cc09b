#pragma once
/// FLOP counts of the layers and networks of core/nn, computed from their shapes (for the GFLOP/s
/// counters of the benchmarks, bench/train_step_bench.cc and bench/encoder_bench.cc).
///
///   const double f = nn::TrainFlops(net, /*in_cols=*/64);   // forward + backward of net at 64 columns
///
/// What counts (one multiply-add is 2 FLOPs):
///  - Linear (in -> out): 2 in out per column (the weight product; the bias is not counted).
///  - Conv2d: 2 (C k k) Cout per output pixel; Conv1d / ConvTranspose1d: 2 (C k) Cout per output step
///    (ConvTranspose1d: per input step).
///  - Gru: 2 3H (in + H) per column (the gate products of one step; the gates' elementwise work is not
///    counted).
///  - LayerNorm / GroupNorm: 5 per value (mean, variance, normalize, gain, bias).
///  - Every other layer (activations, Dropout, MaxPoolGroups, reshapes, layers this file does not know):
///    1 per output value.
/// Backward: 2x forward for layers with parameters (the input gradient and the weight gradient, each a
/// product of the forward's size) and 1x forward for the others. The input gradient of a network's first
/// layer is counted too (a caller may skip it).

#include "core/nn/layer.h"
#include "core/nn/sequential.h"

namespace difftop::nn {

/// Forward FLOPs of `layer` for `in_cols` input columns (see the file comment).
template <class T>
double ForwardFlops(const Layer<T>& layer, Index in_cols);
/// Backward FLOPs: 2x ForwardFlops for a layer with parameters, 1x otherwise.
template <class T>
double BackwardFlops(const Layer<T>& layer, Index in_cols);

/// The sums over the layers of `net`, the columns carried through each layer's OutputCols.
template <class T>
double ForwardFlops(const Sequential<T>& net, Index in_cols);
template <class T>
double BackwardFlops(const Sequential<T>& net, Index in_cols);
/// ForwardFlops + BackwardFlops: one training pass of `net` at `in_cols` columns.
template <class T>
double TrainFlops(const Sequential<T>& net, Index in_cols);
/// One training pass of `net` by ForwardShared / BackwardShared (core/nn/sequential.h) on `groups` groups
/// of `group` columns whose top `shared_rows` input rows are shared, without the own rows' input gradient
/// (IBC's energy in training). The first Linear (in -> out) counts 2 out (in - s) per column plus 2 out s
/// per group forward; backward 2 out (in - s) per column (weight gradient), 1 out per column (the group
/// sums) and 4 out s per group (the shared weight and input gradients). The other layers as in TrainFlops
/// at groups x group columns.
template <class T>
double SharedInputTrainFlops(const Sequential<T>& net, Index shared_rows, Index groups, Index group);

}  // namespace difftop::nn
