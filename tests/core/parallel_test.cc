#include "core/parallel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace difftop {
namespace {

class ParallelTest : public ::testing::Test {
 protected:
  void TearDown() override { SetComputeThreads(1); }
};

TEST_F(ParallelTest, EveryTaskRunsExactlyOnceForAnyThreadCount) {
  for (int threads : {1, 2, 3, 8}) {
    SetComputeThreads(threads);
    for (int64_t n : {0, 1, 2, 7, 100}) {
      std::vector<std::atomic<int>> runs(n);
      ParallelFor(n, [&](int64_t t) { runs[t].fetch_add(1); });
      for (int64_t t = 0; t < n; ++t) EXPECT_EQ(runs[t].load(), 1) << "threads " << threads << " task " << t;
    }
  }
}

// A reduction written by the rule in parallel.h (one partial per fixed chunk, added in chunk order) is
// bit-identical for every thread count; a naive thread-count-dependent split would not be in general.
TEST_F(ParallelTest, ChunkedReductionIsBitIdenticalAcrossThreadCounts) {
  const int64_t n = 10007, chunk = 64;
  std::vector<float> x(n);
  for (int64_t i = 0; i < n; ++i) x[i] = static_cast<float>(std::sin(0.37 * i) * 1e3 + 1e-3 * i);
  auto sum = [&] {
    std::vector<float> partial(NumChunks(n, chunk), 0.0f);
    ParallelFor(NumChunks(n, chunk), [&](int64_t t) {
      for (int64_t i = ChunkBegin(t, chunk); i < ChunkEnd(t, n, chunk); ++i) partial[t] += x[i];
    });
    float s = 0.0f;
    for (float p : partial) s += p;
    return s;
  };
  SetComputeThreads(1);
  const float one = sum();
  for (int threads : {2, 4, 7}) {
    SetComputeThreads(threads);
    for (int rep = 0; rep < 20; ++rep) EXPECT_EQ(sum(), one) << threads;
  }
}

TEST_F(ParallelTest, ChunkBoundsCoverTheRange) {
  EXPECT_EQ(NumChunks(0, 32), 0);
  EXPECT_EQ(NumChunks(64, 32), 2);
  EXPECT_EQ(NumChunks(65, 32), 3);
  EXPECT_EQ(ChunkBegin(2, 32), 64);
  EXPECT_EQ(ChunkEnd(2, 65, 32), 65);
  EXPECT_EQ(ChunkEnd(0, 65, 32), 32);
}

TEST_F(ParallelTest, ExceptionOfATaskIsRethrownAfterAllTasksRan) {
  SetComputeThreads(2);
  std::atomic<int> ran{0};
  EXPECT_THROW(ParallelFor(50,
                           [&](int64_t t) {
                             ran.fetch_add(1);
                             if (t == 13) throw std::runtime_error("task 13");
                           }),
               std::runtime_error);
  EXPECT_EQ(ran.load(), 50);
  // The pool still works after an exception.
  std::atomic<int> again{0};
  ParallelFor(10, [&](int64_t) { again.fetch_add(1); });
  EXPECT_EQ(again.load(), 10);
}

TEST_F(ParallelTest, NestedCallsRunInlineOnTheTasksThread) {
  SetComputeThreads(2);
  std::vector<std::atomic<int>> runs(16);
  ParallelFor(4, [&](int64_t outer) {
    ParallelFor(4, [&](int64_t inner) { runs[outer * 4 + inner].fetch_add(1); });
  });
  for (auto& r : runs) EXPECT_EQ(r.load(), 1);
}

TEST_F(ParallelTest, ThreadCountOutOfRangeIsRefused) {
  EXPECT_THROW(SetComputeThreads(0), std::invalid_argument);
  EXPECT_THROW(SetComputeThreads(65), std::invalid_argument);
  EXPECT_EQ(ComputeThreads(), 1);
}

}  // namespace
}  // namespace difftop
