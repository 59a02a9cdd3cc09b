// The GEMM floor: Eigen's f32 matrix product C (M x N) = A (M x K) B (K x N) on one core, at the shapes
// of the encoders' products, in GFLOP/s (2 M N K per product, per CPU second as Google Benchmark's rate
// counters are, like encoder/'s GFLOP/s). An encoder's FLOPs (core/nn/flops.h) divided by this rate is
// the time its forward + backward would take if it ran at GEMM speed.
//   gemm/f32_conv1/M:1681/N:32/K:54   DrQ conv 1 (6 x 84 x 84 -> 32 x 41 x 41), one sample's im2col product
//   gemm/f32_conv2/M:1521/N:32/K:288  conv 2-4 (32 channels, 3 x 3) as one im2col product of one sample
//   gemm/f32_conv_taps/M:1597/N:32/K:32   conv 2-4 as core/nn/conv2d.cc computes them at stride 1: the 9
//                                          per-tap products of one sample (M = wide rows 38 x 41 + 39,
//                                          N = Cout, K = C), each reading a strided view of the 41 x 41
//                                          planes, summed into one output; no im2col copy
//   gemm/f32_pointnet64, f32_pointnet128   PointNet's shared MLP layers 64 -> 128 and 128 -> 256 over
//                                          8192 points (M = out, N = points, K = in)
//   gemm/f32_mlp/M:256/N:64/K:256     a 256-wide MLP layer at batch 64
// Run: ./build/difftop_bench --benchmark_filter=gemm/
#include <benchmark/benchmark.h>

#include <Eigen/Core>

namespace difftop {
namespace {

constexpr benchmark::TimeUnit kUs = benchmark::kMicrosecond;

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

// The 9 products of a 3 x 3 stride-1 convolution on 41 x 41 planes as Conv2d's wide rows compute them:
// out (M x N) = sum over the taps of X_tap (M x K, outer stride 41 x 41) W_tap^T.
void GemmConvTaps(benchmark::State& state) {
  const Eigen::Index M = state.range(0), N = state.range(1), K = state.range(2);
  constexpr Eigen::Index kSide = 41, kKernel = 3, kPlane = kSide * kSide;
  Eigen::setNbThreads(1);
  const Eigen::VectorXf x = Eigen::VectorXf::Random(K * kPlane);
  const Eigen::MatrixXf W = Eigen::MatrixXf::Random(N, K * kKernel * kKernel);
  Eigen::MatrixXf out(M, N);
  using View = Eigen::Map<const Eigen::MatrixXf, 0, Eigen::OuterStride<>>;
  for (auto _ : state) {
    for (Eigen::Index kx = 0; kx < kKernel; ++kx) {
      for (Eigen::Index ky = 0; ky < kKernel; ++ky) {
        const View xs(x.data() + ky * kSide + kx, M, K, Eigen::OuterStride<>(kPlane));
        const auto w = W.middleCols(K * (ky + kKernel * kx), K).transpose();
        if (kx == 0 && ky == 0) {
          out.noalias() = xs * w;
        } else {
          out.noalias() += xs * w;
        }
      }
    }
    benchmark::ClobberMemory();
  }
  const double flops = 2.0 * static_cast<double>(M * N * K) * kKernel * kKernel;
  state.counters["GFLOP/s"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

BENCHMARK(Gemm)->Name("gemm/f32_conv1")->Args({1681, 32, 54})->ArgNames({"M", "N", "K"})->Unit(kUs);
BENCHMARK(Gemm)->Name("gemm/f32_conv2")->Args({1521, 32, 288})->ArgNames({"M", "N", "K"})->Unit(kUs);
BENCHMARK(GemmConvTaps)
    ->Name("gemm/f32_conv_taps")
    ->Args({1597, 32, 32})
    ->ArgNames({"M", "N", "K"})
    ->Unit(kUs);
BENCHMARK(Gemm)->Name("gemm/f32_pointnet64")->Args({128, 8192, 64})->ArgNames({"M", "N", "K"})->Unit(kUs);
BENCHMARK(Gemm)->Name("gemm/f32_pointnet128")->Args({256, 8192, 128})->ArgNames({"M", "N", "K"})->Unit(kUs);
BENCHMARK(Gemm)->Name("gemm/f32_mlp")->Args({256, 64, 256})->ArgNames({"M", "N", "K"})->Unit(kUs);

}  // namespace
}  // namespace difftop
