// Encoder microbenchmarks (perception/encoders.h): forward + backward with parameter gradients at batch 64,
// the training step of BC / Diffusion / DiffTOP's encoder, in samples per second. Windows of 2 frames
// (n_obs = 2) for both: the image encoder stacks them on channels (6 x 84 x 84, random shift on), PointNet
// runs its shared MLP on 2 x 1024 points per sample. GFLOP/s: the encoder network's forward + backward
// FLOPs (core/nn/flops.h) per second, to compare with the GEMM floor (bench/gemm_bench.cc).
// Run: ./build/difftop_bench --benchmark_filter=encoder/
#include <benchmark/benchmark.h>

#include "core/nn/flops.h"
#include "core/rng.h"
#include "perception/encoders.h"

namespace difftop {
namespace {

void FwdBwd(benchmark::State& state, const std::string& mode, const ObsDims& dims, bool training) {
  const int batch = 64, n_obs = 2;
  EncoderConfig config;  // defaults: DrQ CNN (4 x 32 channels, 3 x 3, first stride 2) / PointNet 64-128-256
  config.latent_dim = 64;
  Rng rng(1);
  const std::unique_ptr<Encoder<float>> enc = MakeEncoder<float>(config, mode, dims, n_obs, &rng);
  ObsBatch obs;
  obs.Resize(dims, batch, n_obs);
  obs.proprio.setRandom();
  obs.points.setRandom();
  for (auto& img : obs.rgb) {
    for (auto& px : img) px = static_cast<uint8_t>(rng.UniformInt(256));
  }
  Encoder<float>::Workspace ws;
  Eigen::MatrixXf z;
  const Eigen::MatrixXf dz = Eigen::MatrixXf::Random(enc->latent_dim(), batch);
  Eigen::VectorXf grad = Eigen::VectorXf::Zero(enc->num_parameters());
  Rng aug(2);
  // One untimed pass: the first touch of the workspace's buffers (~1 GB of activations for PointNet at
  // 131072 points) costs page faults that training pays once, not per step.
  enc->Encode(obs, {training, &aug}, &z, &ws);
  enc->Backward(dz, &ws, &grad);
  for (auto _ : state) {
    enc->Encode(obs, {training, &aug}, &z, &ws);
    enc->Backward(dz, &ws, &grad);
    benchmark::ClobberMemory();
  }
  state.counters["samples/s"] = benchmark::Counter(batch, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["parameters"] = static_cast<double>(enc->num_parameters());
  // The network's input columns: one per sample, or one per point of every frame (PointNet).
  const double flops = nn::TrainFlops(enc->network(), ws.input.cols());
  state.counters["FLOP/step"] = flops;
  state.counters["GFLOP/s"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

ObsDims ImageDims() {
  ObsDims d;
  d.proprio_dim = 6;
  d.cameras = {{"front", 84, 84}};
  return d;
}

ObsDims PointDims() {
  ObsDims d;
  d.proprio_dim = 6;
  d.point_rows = 3;
  d.num_points = 1024;
  return d;
}

void BM_Image(benchmark::State& s) { FwdBwd(s, "rgb", ImageDims(), /*training=*/true); }
void BM_PointNet(benchmark::State& s) { FwdBwd(s, "pointcloud", PointDims(), /*training=*/false); }
BENCHMARK(BM_Image)->Name("encoder/image_84x84_2frames_fwd_bwd_batch64")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PointNet)->Name("encoder/pointnet_1024_fwd_bwd_batch64")->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace difftop
