// Conv1d, ConvTranspose1d and GroupNorm (core/nn/conv1d.h, core/nn/group_norm.h): the direct definitions
// in the time-major layout, the transpose relation between the two convolutions, and finite differences
// of every derivative, alone and stacked as in Diffusion Policy's temporal U-Net.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/nn/conv1d.h"
#include "core/nn/group_norm.h"
#include "core/nn/sequential.h"
#include "tests/core/nn_testing.h"

namespace difftop::nn {
namespace {

using testing::ExpectDerivativesMatch;
using testing::FdOptions;
using testing::RandomMatrix;

Sequential<double> Single(std::unique_ptr<Layer<double>> layer) {
  Sequential<double> net;
  net.Add(std::move(layer));
  return net;
}

void Randomize(Sequential<double>* net, Rng* rng) {
  for (Index i = 0; i < net->num_parameters(); ++i) (*net->mutable_parameters())(i) = rng->Uniform(-1, 1);
}

TEST(NnConv1d, MatchesTheDirectDefinition) {
  // y[o, co] = bias[co] + sum_{j, ci} W[co, ci, j] x[o s - p + j, ci], time-major columns, torch weight
  // (Cout, Cin, k) stored column-major.
  for (const Conv1dShape s : {Conv1dShape{3, 4, 7, 3, 1, 1}, Conv1dShape{2, 3, 8, 3, 2, 1},
                              Conv1dShape{5, 2, 4, 1, 1, 0}, Conv1dShape{2, 2, 5, 5, 1, 2}}) {
    Rng rng(s.kernel * 10 + s.stride);
    Sequential<double> net = Single(std::make_unique<Conv1d<double>>(s));
    Randomize(&net, &rng);
    const Eigen::MatrixXd x = RandomMatrix(s.length * s.in_channels, 2, &rng);
    Sequential<double>::Workspace ws;
    const Eigen::MatrixXd y = net.Forward(x, &ws);
    const auto& conv = static_cast<const Conv1d<double>&>(net.layer(0));
    const Index lo = conv.out_length();
    ASSERT_EQ(y.rows(), lo * s.out_channels);
    const double* w = net.parameters().data();
    const double* bias = w + s.out_channels * s.in_channels * s.kernel;
    for (Index b = 0; b < 2; ++b) {
      for (Index o = 0; o < lo; ++o) {
        for (Index co = 0; co < s.out_channels; ++co) {
          double expected = bias[co];
          for (Index j = 0; j < s.kernel; ++j) {
            const Index l = o * s.stride - s.padding + j;
            if (l < 0 || l >= s.length) continue;
            for (Index ci = 0; ci < s.in_channels; ++ci) {
              // Column-major (Cout, Cin, k): index co + Cout (ci + Cin j).
              expected += w[co + s.out_channels * (ci + s.in_channels * j)] * x(l * s.in_channels + ci, b);
            }
          }
          EXPECT_NEAR(y(o * s.out_channels + co, b), expected, 1e-12);
        }
      }
    }
  }
}

TEST(NnConv1d, OutputLengthsFollowTorch) {
  EXPECT_EQ(Conv1d<double>(Conv1dShape{1, 1, 16, 5, 1, 2}).out_length(), 16);
  EXPECT_EQ(Conv1d<double>(Conv1dShape{1, 1, 16, 3, 2, 1}).out_length(), 8);  // DP's Downsample1d
  EXPECT_EQ(Conv1d<double>(Conv1dShape{1, 1, 7, 3, 2, 1}).out_length(), 4);
  EXPECT_EQ(ConvTranspose1d<double>(Conv1dShape{1, 1, 8, 4, 2, 1}).out_length(), 16);  // DP's Upsample1d
  EXPECT_EQ(ConvTranspose1d<double>(Conv1dShape{1, 1, 3, 3, 1, 0}).out_length(), 5);
}

TEST(NnConv1d, TransposedConvolutionIsTheAdjointOfConvolution) {
  // <conv(x), y> = <x, conv_t(y)> with the same weight array and zero biases, for shapes where the
  // transposed output has the convolution's input length.
  for (const Conv1dShape s :
       {Conv1dShape{3, 4, 7, 3, 2, 1}, Conv1dShape{2, 5, 6, 5, 1, 2}, Conv1dShape{4, 2, 16, 4, 2, 1}}) {
    Rng rng(s.length + s.kernel);
    Sequential<double> conv = Single(std::make_unique<Conv1d<double>>(s));
    Randomize(&conv, &rng);
    const Index lo = static_cast<const Conv1d<double>&>(conv.layer(0)).out_length();
    Sequential<double> convt = Single(std::make_unique<ConvTranspose1d<double>>(
        Conv1dShape{s.out_channels, s.in_channels, lo, s.kernel, s.stride, s.padding}));
    ASSERT_EQ(convt.out_rows(), conv.in_rows());
    const Index nw = s.out_channels * s.in_channels * s.kernel;
    convt.mutable_parameters()->head(nw) = conv.parameters().head(nw);
    convt.mutable_parameters()->tail(s.in_channels).setZero();
    conv.mutable_parameters()->tail(s.out_channels).setZero();
    const Eigen::MatrixXd x = RandomMatrix(conv.in_rows(), 3, &rng),
                          y = RandomMatrix(conv.out_rows(), 3, &rng);
    Sequential<double>::Workspace ws1, ws2;
    const double lhs = (conv.Forward(x, &ws1).array() * y.array()).sum();
    const double rhs = (x.array() * convt.Forward(y, &ws2).array()).sum();
    EXPECT_NEAR(lhs, rhs, 1e-11 * std::max(1.0, std::abs(lhs)));
  }
}

TEST(NnConv1d, MatchesFiniteDifferences) {
  for (const Conv1dShape s : {Conv1dShape{3, 4, 6, 3, 1, 1}, Conv1dShape{2, 3, 8, 3, 2, 1},
                              Conv1dShape{4, 2, 5, 1, 1, 0}, Conv1dShape{2, 2, 4, 5, 1, 2}}) {
    Rng rng(s.in_channels * 7 + s.kernel);
    Sequential<double> net = Single(std::make_unique<Conv1d<double>>(s));
    ExpectDerivativesMatch(&net, RandomMatrix(net.in_rows(), 3, &rng), 100 + s.kernel);
    FdOptions multi;
    multi.k = 3;
    ExpectDerivativesMatch(&net, RandomMatrix(net.in_rows(), 2, &rng), 200 + s.kernel, 1e-6, multi);
  }
}

TEST(NnConvTranspose1d, MatchesFiniteDifferences) {
  for (const Conv1dShape s :
       {Conv1dShape{3, 2, 4, 4, 2, 1}, Conv1dShape{2, 3, 5, 3, 1, 1}, Conv1dShape{2, 2, 3, 3, 2, 0}}) {
    Rng rng(s.in_channels * 11 + s.kernel);
    Sequential<double> net = Single(std::make_unique<ConvTranspose1d<double>>(s));
    ExpectDerivativesMatch(&net, RandomMatrix(net.in_rows(), 3, &rng), 300 + s.kernel);
    FdOptions multi;
    multi.k = 2;
    ExpectDerivativesMatch(&net, RandomMatrix(net.in_rows(), 2, &rng), 400 + s.kernel, 1e-6, multi);
  }
}

TEST(NnConv1d, RejectsShapesThatDoNotFit) {
  EXPECT_THAT(
      [] {
        try {
          Conv1d<double>(Conv1dShape{1, 1, 2, 5, 1, 1});
        } catch (const std::invalid_argument& e) {
          return std::string(e.what());
        }
        return std::string();
      }(),
      ::testing::HasSubstr("kernel 5 does not fit the padded input of 4 steps"));
  EXPECT_THROW(Conv1d<double>(Conv1dShape{0, 1, 4, 1, 1, 0}), std::invalid_argument);
  EXPECT_THROW(ConvTranspose1d<double>(Conv1dShape{1, 1, 1, 2, 1, 1}), std::invalid_argument);
}

TEST(NnGroupNorm, NormalizesEachGroupOverChannelsAndSteps) {
  Rng rng(51);
  const Index groups = 2, channels = 4, length = 5;
  Sequential<double> net = Single(std::make_unique<GroupNorm<double>>(groups, channels, length));
  net.Initialize(&rng);  // gain 1, bias 0
  Sequential<double>::Workspace ws;
  const Eigen::MatrixXd x =
      3.0 * RandomMatrix(channels * length, 2, &rng) + Eigen::MatrixXd::Constant(20, 2, 1.5);
  const Eigen::MatrixXd y = net.Forward(x, &ws);
  for (Index b = 0; b < 2; ++b) {
    const Eigen::Map<const Eigen::MatrixXd> yb(y.col(b).data(), channels, length);
    const Eigen::Map<const Eigen::MatrixXd> xb(x.col(b).data(), channels, length);
    for (Index g = 0; g < groups; ++g) {
      const Eigen::MatrixXd group = yb.middleRows(2 * g, 2);
      EXPECT_NEAR(group.mean(), 0.0, 1e-12);
      EXPECT_NEAR(group.squaredNorm() / 10.0, 1.0, 1e-4);
      // The direct formula for one entry: step 3, channel 2 g + 1.
      const Eigen::MatrixXd xg = xb.middleRows(2 * g, 2);
      const double mean = xg.mean(), var = (xg.array() - mean).square().mean();
      EXPECT_NEAR(yb(2 * g + 1, 3), (xb(2 * g + 1, 3) - mean) / std::sqrt(var + 1e-5), 1e-12);
    }
  }
  EXPECT_EQ(net.parameter_tensors()[0].name, "0.weight");
  EXPECT_EQ(net.parameter_tensors()[1].shape, (std::vector<int64_t>{4}));
}

TEST(NnGroupNorm, MatchesFiniteDifferences) {
  for (const auto& [groups, channels, length] :
       {std::tuple<Index, Index, Index>{2, 4, 3}, {1, 3, 4}, {3, 3, 2}}) {
    Rng rng(groups * 100 + channels);
    Sequential<double> net = Single(std::make_unique<GroupNorm<double>>(groups, channels, length));
    ExpectDerivativesMatch(&net, 2.0 * RandomMatrix(channels * length, 3, &rng), 500 + groups);
    FdOptions multi;
    multi.k = 3;
    ExpectDerivativesMatch(&net, RandomMatrix(channels * length, 2, &rng), 600 + groups, 1e-6, multi);
  }
  EXPECT_THROW(GroupNorm<double>(3, 4, 2), std::invalid_argument);
}

TEST(NnConv1d, ConvGroupNormMishBlockMatchesFiniteDifferences) {
  // Diffusion Policy's Conv1dBlock (Conv1d -> GroupNorm -> Mish) followed by its Downsample1d and
  // Upsample1d.
  Rng rng(71);
  Sequential<double> net;
  net.Add(std::make_unique<Conv1d<double>>(Conv1dShape{2, 4, 8, 5, 1, 2}))
      .Add(std::make_unique<GroupNorm<double>>(2, 4, 8))
      .Add(std::make_unique<ActivationLayer<double>>(Activation::kMish, 32))
      .Add(std::make_unique<Conv1d<double>>(Conv1dShape{4, 4, 8, 3, 2, 1}))
      .Add(std::make_unique<ConvTranspose1d<double>>(Conv1dShape{4, 3, 4, 4, 2, 1}));
  EXPECT_EQ(net.out_rows(), 8 * 3);
  ExpectDerivativesMatch(&net, RandomMatrix(16, 3, &rng), 71);
}

}  // namespace
}  // namespace difftop::nn
