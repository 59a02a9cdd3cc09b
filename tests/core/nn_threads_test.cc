// The convolution, pooling and normalization layers give bit-identical results for 1 and 2 compute threads
// (core/parallel.h): forward output, input gradient and parameter gradient compared with ==, batch 64.

#include <gtest/gtest.h>

#include <memory>

#include "core/nn/conv1d.h"
#include "core/nn/conv2d.h"
#include "core/nn/group_norm.h"
#include "core/nn/max_pool_groups.h"
#include "core/parallel.h"
#include "core/rng.h"

namespace difftop::nn {
namespace {

constexpr Index kBatch = 64;

struct Outputs {
  Eigen::MatrixXf y, dx, ydot;
  Eigen::VectorXf grad;
};

// Forward, Backward (input and parameter gradient, accumulated onto a non-zero start) and Tangent of
// `layer` at `threads` threads, with a fresh cache. `in_cols` input columns (kBatch groups for pooling).
Outputs Run(const Layer<float>& layer, int threads, Index in_cols) {
  SetComputeThreads(threads);
  Rng rng(7);
  Eigen::VectorXf theta(layer.num_parameters());
  for (Index i = 0; i < theta.size(); ++i) theta(i) = static_cast<float>(rng.Uniform(-1, 1));
  Eigen::MatrixXf x(layer.in_rows(), in_cols), xdot(layer.in_rows(), in_cols);
  for (Index i = 0; i < x.size(); ++i) x(i) = static_cast<float>(rng.Uniform(-1, 1));
  for (Index i = 0; i < xdot.size(); ++i) xdot(i) = static_cast<float>(rng.Uniform(-1, 1));
  Eigen::MatrixXf dy(layer.out_rows(), layer.OutputCols(in_cols));
  for (Index i = 0; i < dy.size(); ++i) dy(i) = static_cast<float>(rng.Uniform(-1, 1));
  const std::unique_ptr<LayerCache> cache = layer.NewCache();
  Outputs o;
  o.grad = Eigen::VectorXf::Constant(layer.num_parameters(), 0.25f);
  layer.Forward(theta.data(), x, &o.y, cache.get(), {});
  layer.Backward(theta.data(), x, o.y, dy, cache.get(), &o.dx, o.grad.size() > 0 ? o.grad.data() : nullptr);
  layer.Tangent(theta.data(), x, o.y, xdot, cache.get(), &o.ydot);
  SetComputeThreads(1);
  return o;
}

void ExpectSameForOneAndTwoThreads(const Layer<float>& layer, Index in_cols = kBatch) {
  const Outputs one = Run(layer, 1, in_cols), two = Run(layer, 2, in_cols);
  ASSERT_EQ(one.y.rows(), layer.out_rows());
  EXPECT_GT(one.y.cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_GT(one.dx.cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_TRUE(one.y == two.y) << layer.type_name() << ": forward output";
  EXPECT_TRUE(one.dx == two.dx) << layer.type_name() << ": input gradient";
  EXPECT_TRUE(one.grad == two.grad) << layer.type_name() << ": parameter gradient";
  EXPECT_TRUE(one.ydot == two.ydot) << layer.type_name() << ": tangent";
}

TEST(NnThreads, Conv2dIsBitIdenticalForOneAndTwoThreads) {
  Conv2dShape s;
  s.in_channels = 6;
  s.in_height = s.in_width = 21;
  s.out_channels = 8;
  s.kernel = 3;
  s.stride = 2;
  s.padding = 1;
  ExpectSameForOneAndTwoThreads(Conv2d<float>(s));
  s.stride = 1;
  s.padding = 0;
  ExpectSameForOneAndTwoThreads(Conv2d<float>(s));
}

TEST(NnThreads, MaxPoolGroupsIsBitIdenticalForOneAndTwoThreads) {
  ExpectSameForOneAndTwoThreads(MaxPoolGroups<float>(16, 32), kBatch * 32);
}

TEST(NnThreads, Conv1dAndConvTranspose1dAreBitIdenticalForOneAndTwoThreads) {
  Conv1dShape s;
  s.in_channels = 8;
  s.out_channels = 16;
  s.length = 16;
  s.kernel = 5;
  s.stride = 1;
  s.padding = 2;
  ExpectSameForOneAndTwoThreads(Conv1d<float>(s));
  s.kernel = 3;
  s.stride = 2;
  s.padding = 1;
  ExpectSameForOneAndTwoThreads(Conv1d<float>(s));
  s.kernel = 4;
  s.stride = 2;
  s.padding = 1;
  ExpectSameForOneAndTwoThreads(ConvTranspose1d<float>(s));
}

TEST(NnThreads, GroupNormIsBitIdenticalForOneAndTwoThreads) {
  ExpectSameForOneAndTwoThreads(GroupNorm<float>(4, 16, 8));
}

}  // namespace
}  // namespace difftop::nn
