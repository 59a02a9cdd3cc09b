// The GEMM floor: Eigen's f32 matrix product C (M x N) = A (M x K) B (K x N) on one core, at the shapes
// of the encoders' products, in GFLOP/s (2 M N K per product). An encoder's FLOPs (core/nn/flops.h)
// divided by this rate is the time its forward + backward would take if it ran at GEMM speed.
//   gemm/f32_conv1_1681x32x54    DrQ conv 1 (6 x 84 x 84 -> 32 x 41 x 41), one sample's im2col product
//   gemm/f32_conv2_1521x32x288   conv 2-4 (32 channels, 3 x 3), one sample
//   gemm/f32_pointnet_128x8192x64, _256x8192x128   PointNet's shared MLP over 8192 points (4 frames)
//   gemm/f32_mlp_256x64x256      a 256-wide MLP layer at batch 64
// Run: ./build/difftop_bench --benchmark_filter=gemm/
#include <benchmark/benchmark.h>

#include <Eigen/Core>

namespace difftop {
namespace {

void Gemm(benchmark::State& state) {
  const Eigen::Index M = state.range(0), N = state.range(1), K = state.range(2);
  Eigen::setNbThreads(1);
  const Eigen::MatrixXf A = Eigen::MatrixXf::Random(M, K), B = Eigen::MatrixXf::Random(K, N);
  Eigen::MatrixXf C(M, N);
  for (auto _ : state) {
    C.noalias() = A * B;
    benchmark::ClobberMemory();
  }
  const double flops = 2.0 * static_cast<double>(M) * static_cast<double>(N) * static_cast<double>(K);
  state.counters["GFLOP/s"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

BENCHMARK(Gemm)->Name("gemm/f32_conv1_1681x32x54")->Args({1681, 32, 54})->Unit(benchmark::kMicrosecond);
BENCHMARK(Gemm)->Name("gemm/f32_conv2_1521x32x288")->Args({1521, 32, 288})->Unit(benchmark::kMicrosecond);
BENCHMARK(Gemm)->Name("gemm/f32_pointnet_128x8192x64")->Args({128, 8192, 64})->Unit(benchmark::kMicrosecond);
BENCHMARK(Gemm)->Name("gemm/f32_pointnet_256x8192x128")->Args({256, 8192, 128})->Unit(benchmark::kMicrosecond);
BENCHMARK(Gemm)->Name("gemm/f32_mlp_256x64x256")->Args({256, 64, 256})->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace difftop
