// The FLOP counts of core/nn/flops.h: each layer's count from its shape, the backward factors, and a
// network's sum with its columns carried through pooling layers.

#include <gtest/gtest.h>

#include "core/nn/conv2d.h"
#include "core/nn/flops.h"
#include "core/nn/gru.h"
#include "core/nn/layers.h"
#include "core/nn/max_pool_groups.h"
#include "core/nn/sequential.h"

namespace difftop::nn {
namespace {

TEST(NnFlopsTest, LinearIsTwiceInTimesOutPerColumn) {
  const Linear<float> linear(36, 256);
  EXPECT_DOUBLE_EQ(ForwardFlops<float>(linear, 64), 2.0 * 36 * 256 * 64);
  EXPECT_DOUBLE_EQ(BackwardFlops<float>(linear, 64), 2.0 * 2.0 * 36 * 256 * 64);
  EXPECT_DOUBLE_EQ(ForwardFlops<float>(linear, 0), 0.0);
}

TEST(NnFlopsTest, Conv2dCountsEveryOutputPixel) {
  Conv2dShape s;
  s.in_channels = 6;
  s.in_height = s.in_width = 84;
  s.out_channels = 32;
  s.kernel = 3;
  s.stride = 2;
  const Conv2d<float> conv(s);
  ASSERT_EQ(s.out_height(), 41);
  EXPECT_DOUBLE_EQ(ForwardFlops<float>(conv, 2), 2.0 * (6 * 3 * 3) * 32 * 41 * 41 * 2);
}

TEST(NnFlopsTest, GruCountsTheGateProductsOfEveryStep) {
  GruShape s;
  s.input_dim = 70;
  s.hidden_dim = 400;
  s.seq_len = 10;
  const Gru<float> gru(s);
  EXPECT_DOUBLE_EQ(ForwardFlops<float>(gru, 320), 2.0 * 3 * 400 * (70 + 400) * 320);
  EXPECT_DOUBLE_EQ(BackwardFlops<float>(gru, 320), 2.0 * ForwardFlops<float>(gru, 320));
}

TEST(NnFlopsTest, ElementwiseLayersCountTheirOutputsAndBackwardOnce) {
  const ActivationLayer<float> relu(Activation::kReLU, 256);
  EXPECT_DOUBLE_EQ(ForwardFlops<float>(relu, 64), 256.0 * 64);
  EXPECT_DOUBLE_EQ(BackwardFlops<float>(relu, 64), 256.0 * 64);
  const LayerNorm<float> norm(64);
  EXPECT_DOUBLE_EQ(ForwardFlops<float>(norm, 10), 5.0 * 64 * 10);
  EXPECT_DOUBLE_EQ(BackwardFlops<float>(norm, 10), 2.0 * 5.0 * 64 * 10);  // it has a gain and a bias
}

TEST(NnFlopsTest, MlpIsTheSumOfItsLayers) {
  Rng rng(1);
  const Sequential<float> mlp = MakeMlp<float>({10, 20, 3}, Activation::kReLU, false, Activation::kIdentity, &rng);
  const double linears = 2.0 * 10 * 20 * 7 + 2.0 * 20 * 3 * 7, relu = 20.0 * 7;
  EXPECT_DOUBLE_EQ(ForwardFlops(mlp, 7), linears + relu);
  EXPECT_DOUBLE_EQ(BackwardFlops(mlp, 7), 2.0 * linears + relu);
  EXPECT_DOUBLE_EQ(TrainFlops(mlp, 7), 3.0 * linears + 2.0 * relu);
}

TEST(NnFlopsTest, SharedInputCountsTheSharedProductOncePerGroup) {
  // IBC's energy: [10 shared; 2 own] -> 20 -> ReLU -> 1, 3 groups of 5 columns.
  Rng rng(2);
  const Sequential<float> mlp = MakeMlp<float>({12, 20, 1}, Activation::kReLU, false, Activation::kIdentity, &rng);
  const double first = 2.0 * 20 * 2 * 15 + 2.0 * 20 * 10 * 3;                  // own rows per column, shared per group
  const double first_backward = 2.0 * 20 * 2 * 15 + 20.0 * 15 + 4.0 * 20 * 10 * 3;  // dW_O, group sums, dW_S and dS
  const double rest = 2.0 * 20.0 * 15 + 3.0 * 2.0 * 20 * 1 * 15;              // ReLU fwd + bwd, last Linear
  EXPECT_DOUBLE_EQ(SharedInputTrainFlops(mlp, 10, 3, 5), first + first_backward + rest);
  EXPECT_LT(SharedInputTrainFlops(mlp, 10, 3, 5), TrainFlops(mlp, 15));
}

TEST(NnFlopsTest, ColumnsShrinkThroughPooling) {
  // PointNet's shape: a per-point Linear on 4 samples x 5 points, max-pooled to 4 columns, then a Linear.
  Sequential<float> net;
  net.Add(std::make_unique<Linear<float>>(3, 8));
  net.Add(std::make_unique<MaxPoolGroups<float>>(8, 5));
  net.Add(std::make_unique<Linear<float>>(8, 2));
  EXPECT_DOUBLE_EQ(ForwardFlops(net, 20), 2.0 * 3 * 8 * 20 + 8.0 * 4 + 2.0 * 8 * 2 * 4);
}

}  // namespace
}  // namespace difftop::nn
