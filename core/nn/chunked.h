#pragma once
/// How the dense layers (Linear, Gru) split their products into tasks for the compute threads
/// (core/parallel.h). The split depends only on the shapes, never on the thread count, and every task
/// writes only its own rows or columns of the result (no partial sums to add), so a layer's outputs and
/// gradients are bit-identical for any number of threads. A product smaller than two chunks, or with less
/// than kMinParallelWork multiply-adds, is one task run inline on the calling thread: the solver's 1-20
/// column products pay a comparison, not a thread hand-off.

#include <cstdint>

#include "core/nn/layer.h"
#include "core/parallel.h"

namespace difftop::nn {

inline constexpr Index kColumnChunk = 64;  // least columns per task of a product over a batch
inline constexpr Index kRowChunk = 48;     // least rows per task (Eigen's float GEMM kernel is 48 rows)
inline constexpr Index kMaxTasks = 8;      // larger products get larger chunks, about this many
// Weight gradients W += dY X^T over a long batch: each row task packs all of X again, so they take two.
inline constexpr Index kWeightGradientTasks = 2;
inline constexpr Index kMinParallelWork = Index{1} << 20;  // multiply-adds below which a product runs inline

/// The chunk of n items: at least `least`, a multiple of `multiple`, about n / max_tasks (each task's
/// product is then large enough to pay for packing its operands once).
inline Index ChunkSize(Index n, Index least, Index multiple, Index max_tasks = kMaxTasks) {
  const Index even = (n + max_tasks - 1) / max_tasks;
  const Index rounded = (even + multiple - 1) / multiple * multiple;
  return rounded > least ? rounded : least;
}

/// f(c0, n) for the column chunks [c0, c0 + n) of [0, cols) (ChunkSize(cols, kColumnChunk, 16) each); one
/// call f(0, cols) when cols < 2 kColumnChunk or work < kMinParallelWork.
template <class F>
void ForColumnChunks(Index cols, Index work, F&& f) {
  if (cols < 2 * kColumnChunk || work < kMinParallelWork) {
    f(Index{0}, cols);
    return;
  }
  const Index chunk = ChunkSize(cols, kColumnChunk, 16);
  ParallelFor(NumChunks(cols, chunk), [&](int64_t t) {
    const Index begin = ChunkBegin(t, chunk);
    f(begin, ChunkEnd(t, cols, chunk) - begin);
  });
}

/// The rows of each task of ForRowChunks(rows, work, ...) (rows when it runs inline), for a caller that
/// keeps per-task state (task r0 / RowChunkSize).
inline Index RowChunkSize(Index rows, Index work, Index max_tasks = kMaxTasks) {
  return rows < 2 * kRowChunk || work < kMinParallelWork ? rows : ChunkSize(rows, kRowChunk, kRowChunk, max_tasks);
}

/// f(r0, n) for the row chunks [r0, r0 + n) of [0, rows) (ChunkSize(rows, kRowChunk, kRowChunk, max_tasks)
/// each); one call f(0, rows) when rows < 2 kRowChunk or work < kMinParallelWork.
template <class F>
void ForRowChunks(Index rows, Index work, F&& f, Index max_tasks = kMaxTasks) {
  const Index chunk = RowChunkSize(rows, work, max_tasks);
  if (chunk == rows) {
    f(Index{0}, rows);
    return;
  }
  ParallelFor(NumChunks(rows, chunk), [&](int64_t t) {
    const Index begin = ChunkBegin(t, chunk);
    f(begin, ChunkEnd(t, rows, chunk) - begin);
  });
}

}  // namespace difftop::nn
