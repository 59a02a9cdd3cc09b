// Network microbenchmarks (core/nn). Run: ./build/difftop_bench --benchmark_filter=mlp/
// FLOP counts are 2 per multiply-add of the dense layers (activations and LayerNorm are not counted).

#include <benchmark/benchmark.h>

#include "core/nn/packed_matrix.h"
#include "core/nn/sequential.h"

namespace difftop::nn {
namespace {

double MacsPerColumn(const std::vector<int>& dims) {
  double macs = 0;
  for (std::size_t i = 0; i + 1 < dims.size(); ++i) macs += double(dims[i]) * dims[i + 1];
  return macs;
}

Sequential<float> Net(const std::vector<int>& dims, Activation a) {
  Rng rng(1);
  return MakeMlp<float>(dims, a, false, Activation::kIdentity, &rng);
}

// Forward + backward with parameter gradients (the training step of one sample / one batch).
void FwdBwd(benchmark::State& state, const std::vector<int>& dims, Activation a, Index batch) {
  const Sequential<float> net = Net(dims, a);
  Sequential<float>::Workspace ws;
  const Eigen::MatrixXf x = Eigen::MatrixXf::Random(dims.front(), batch);
  const Eigen::MatrixXf dy = Eigen::MatrixXf::Random(dims.back(), batch);
  Eigen::VectorXf grad = Eigen::VectorXf::Zero(net.num_parameters());
  for (auto _ : state) {
    benchmark::DoNotOptimize(net.Forward(x, &ws).data());
    net.Backward(dy, &ws, nullptr, &grad);
    benchmark::ClobberMemory();
  }
  // Forward W x, backward dW += dy x^T and dx = W^T dy (not for the first layer).
  const double macs = MacsPerColumn(dims) * 3 - double(dims[0]) * dims[1];
  state.counters["GFLOP/s"] =
      benchmark::Counter(2 * macs * batch * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

void BM_FwdBwdBatch1Relu64(benchmark::State& s) { FwdBwd(s, {64, 256, 256, 32}, Activation::kReLU, 1); }
void BM_FwdBwdBatch1Elu36(benchmark::State& s) { FwdBwd(s, {36, 256, 256, 32}, Activation::kELU, 1); }
void BM_FwdBwdBatch64Relu64(benchmark::State& s) { FwdBwd(s, {64, 256, 256, 32}, Activation::kReLU, 64); }
void BM_FwdBwdBatch64Elu36(benchmark::State& s) { FwdBwd(s, {36, 256, 256, 32}, Activation::kELU, 64); }
BENCHMARK(BM_FwdBwdBatch1Relu64)->Name("mlp/fwd_bwd_batch1/relu_64-256-256-32");
BENCHMARK(BM_FwdBwdBatch1Elu36)->Name("mlp/fwd_bwd_batch1/elu_36-256-256-32");
BENCHMARK(BM_FwdBwdBatch64Relu64)->Name("mlp/fwd_bwd_batch64/relu_64-256-256-32");
BENCHMARK(BM_FwdBwdBatch64Elu36)->Name("mlp/fwd_bwd_batch64/elu_36-256-256-32");

void BM_Forward(benchmark::State& state) {
  const std::vector<int> dims = {36, 256, 256, 32};
  const Sequential<float> net = Net(dims, Activation::kELU);
  Sequential<float>::Workspace ws;
  const Eigen::MatrixXf x = Eigen::MatrixXf::Random(36, 1);
  for (auto _ : state) benchmark::DoNotOptimize(net.Forward(x, &ws).data());
  state.counters["GFLOP/s"] =
      benchmark::Counter(2 * MacsPerColumn(dims) * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_Forward)->Name("mlp/fwd_batch1/elu_36-256-256-32");

// The DiffTOP Jacobian pass: one primal column, 60 tangent columns (H * na = 5 * 4 * 3 ...), through the
// dynamics MLP 36-256-256-32 ELU. "tangent_only" re-uses the Forward; "with_forward" includes it.
void BM_Tangent60(benchmark::State& state) {
  const std::vector<int> dims = {36, 256, 256, 32};
  const Sequential<float> net = Net(dims, Activation::kELU);
  Sequential<float>::Workspace ws;
  const Eigen::MatrixXf x = Eigen::MatrixXf::Random(36, 1), v = Eigen::MatrixXf::Random(36, 60);
  const bool with_forward = state.range(0) != 0;
  net.Forward(x, &ws);
  for (auto _ : state) {
    if (with_forward) benchmark::DoNotOptimize(net.Forward(x, &ws).data());
    benchmark::DoNotOptimize(net.Tangent(v, &ws).data());
  }
  const double flops = 2 * MacsPerColumn(dims) * (60 + (with_forward ? 1 : 0));
  state.counters["GFLOP/s"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_Tangent60)->Name("mlp/tangent_60cols/elu_36-256-256-32/tangent_only")->Arg(0);
BENCHMARK(BM_Tangent60)->Name("mlp/tangent_60cols/elu_36-256-256-32/with_forward")->Arg(1);

// Second order at batch 1: Forward, Tangent (K = 1) and TangentBackward with parameter gradients, i.e. the
// gradient of u^T J(x) v w.r.t. x, v and theta.
void BM_TangentBackward(benchmark::State& state) {
  const std::vector<int> dims = {36, 256, 256, 32};
  const Sequential<float> net = Net(dims, Activation::kELU);
  Sequential<float>::Workspace ws;
  const Eigen::MatrixXf x = Eigen::MatrixXf::Random(36, 1), v = Eigen::MatrixXf::Random(36, 1);
  const Eigen::MatrixXf u = Eigen::MatrixXf::Random(32, 1), empty;
  Eigen::MatrixXf xbar, vbar;
  Eigen::VectorXf grad = Eigen::VectorXf::Zero(net.num_parameters());
  for (auto _ : state) {
    net.Forward(x, &ws);
    net.Tangent(v, &ws);
    net.TangentBackward(empty, u, &ws, &xbar, &vbar, &grad);
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_TangentBackward)->Name("mlp/tangent_backward_batch1/elu_36-256-256-32");

}  // namespace
}  // namespace difftop::nn

namespace difftop {
namespace {
// W (256 x 256) times X (256 x K): Eigen's GEMM (packs W on every product) against PackedMatrix (W
// packed once), for the solver's per-step tangent widths K = na * (k + 1) and the primal column K = 1.
void BM_GemmEigen(benchmark::State& state) {
  const Eigen::Index k = state.range(0);
  const Eigen::MatrixXf W = Eigen::MatrixXf::Random(256, 256), X = Eigen::MatrixXf::Random(256, k);
  Eigen::MatrixXf Y(256, k);
  for (auto _ : state) {
    Y.noalias() = W * X;
    benchmark::DoNotOptimize(Y.data());
  }
  state.counters["GFLOPs"] = benchmark::Counter(2.0 * 256 * 256 * k * state.iterations() / 1e9,
                                                benchmark::Counter::kIsRate);
}
void BM_GemmPacked(benchmark::State& state) {
  const Eigen::Index k = state.range(0);
  const Eigen::MatrixXf W = Eigen::MatrixXf::Random(256, 256), X = Eigen::MatrixXf::Random(256, k);
  Eigen::MatrixXf Y(256, k);
  nn::PackedMatrix<float> packed;
  packed.Pack(W.data(), 256, 256);
  for (auto _ : state) {
    packed.Multiply(X, &Y);
    benchmark::DoNotOptimize(Y.data());
  }
  state.counters["GFLOPs"] = benchmark::Counter(2.0 * 256 * 256 * k * state.iterations() / 1e9,
                                                benchmark::Counter::kIsRate);
}
BENCHMARK(BM_GemmEigen)->Name("mlp/gemm_256x256/eigen")->Arg(1)->Arg(4)->Arg(12)->Arg(20)->ArgName("K");
BENCHMARK(BM_GemmPacked)->Name("mlp/gemm_256x256/packed")->Arg(1)->Arg(4)->Arg(12)->Arg(20)->ArgName("K");
}  // namespace
}  // namespace difftop
