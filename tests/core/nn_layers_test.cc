// Finite-difference checks of every dense layer (core/nn/layers.h), alone and behind a Linear.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/nn/layers.h"
#include "core/nn/sequential.h"
#include "tests/core/nn_testing.h"

namespace difftop::nn {
namespace {

using testing::ExpectDerivativesMatch;
using testing::FdOptions;
using testing::RandomMatrix;

constexpr Activation kAllActivations[] = {Activation::kIdentity, Activation::kReLU, Activation::kELU,
                                          Activation::kMish, Activation::kTanh};

Sequential<double> Single(std::unique_ptr<Layer<double>> layer) {
  Sequential<double> net;
  net.Add(std::move(layer));
  return net;
}

TEST(NnLayers, LinearMatchesFiniteDifferences) {
  for (uint64_t seed : {1, 2, 3}) {
    Rng rng(seed);
    Sequential<double> net = Single(std::make_unique<Linear<double>>(4, 3));
    ExpectDerivativesMatch(&net, RandomMatrix(4, 5, &rng), seed);
  }
}

TEST(NnLayers, LinearBatchOneUsesTheSameMath) {
  Rng rng(4);
  Sequential<double> net = Single(std::make_unique<Linear<double>>(6, 2));
  ExpectDerivativesMatch(&net, RandomMatrix(6, 1, &rng), 4);
  FdOptions multi;
  multi.k = 4;
  ExpectDerivativesMatch(&net, RandomMatrix(6, 1, &rng), 5, 1e-6, multi);
}

TEST(NnLayers, ActivationsMatchFiniteDifferencesAwayFromKinks) {
  for (Activation a : kAllActivations) {
    for (uint64_t seed : {11, 12, 13}) {
      SCOPED_TRACE(ActivationName(a));
      Rng rng(seed);
      Sequential<double> net = Single(std::make_unique<ActivationLayer<double>>(a, 5));
      // |x| >= 0.05 keeps ReLU's and ELU's kinks out of the FD stencils; scaled to +-3 for saturation.
      ExpectDerivativesMatch(&net, 3.0 * RandomMatrix(5, 4, &rng, 0.05), seed);
    }
  }
}

TEST(NnLayers, ActivationsAtEdgePoints) {
  // Saturated and near-zero inputs (|x| > FD step), and x = 0 for the activations smooth there.
  Eigen::MatrixXd x(6, 1);
  x << -30.0, -8.0, -1e-3, 1e-3, 8.0, 30.0;
  for (Activation a : kAllActivations) {
    SCOPED_TRACE(ActivationName(a));
    Sequential<double> net = Single(std::make_unique<ActivationLayer<double>>(a, 6));
    ExpectDerivativesMatch(&net, x, 21);
  }
  Eigen::MatrixXd zero = Eigen::MatrixXd::Zero(3, 2);
  for (Activation a : {Activation::kIdentity, Activation::kMish, Activation::kTanh}) {
    SCOPED_TRACE(ActivationName(a));
    Sequential<double> net = Single(std::make_unique<ActivationLayer<double>>(a, 3));
    ExpectDerivativesMatch(&net, zero, 22);
  }
}

TEST(NnLayers, SubgradientConventionsAtZero) {
  // Documented in layers.h: ReLU'(0) = 0, ELU'(0) = 1 (continuous), ELU''(0) = 1 (the x <= 0 side).
  Eigen::MatrixXd x = Eigen::MatrixXd::Zero(1, 1), ones = Eigen::MatrixXd::Ones(1, 1);
  for (auto [a, d1, d2] : {std::tuple{Activation::kReLU, 0.0, 0.0}, std::tuple{Activation::kELU, 1.0, 1.0}}) {
    SCOPED_TRACE(ActivationName(a));
    Sequential<double> net = Single(std::make_unique<ActivationLayer<double>>(a, 1));
    Sequential<double>::Workspace ws;
    EXPECT_EQ(net.Forward(x, &ws)(0, 0), 0.0);
    Eigen::MatrixXd dx;
    net.Backward(ones, &ws, &dx, nullptr);
    EXPECT_EQ(dx(0, 0), d1);
    EXPECT_EQ(net.Tangent(ones, &ws)(0, 0), d1);
    Eigen::MatrixXd xbar, vbar;
    net.TangentBackward(Eigen::MatrixXd(), ones, &ws, &xbar, &vbar, nullptr);  // xbar = s''(0) * v * ydotbar
    EXPECT_EQ(xbar(0, 0), d2);
    EXPECT_EQ(vbar(0, 0), d1);
  }
}

TEST(NnLayers, ActivationValues) {
  Eigen::MatrixXd x(4, 1);
  x << -1.0, 0.0, 0.5, 25.0;
  auto eval = [&](Activation a) {
    Sequential<double> net = Single(std::make_unique<ActivationLayer<double>>(a, 4));
    Sequential<double>::Workspace ws;
    return Eigen::MatrixXd(net.Forward(x, &ws));
  };
  const Eigen::MatrixXd relu = eval(Activation::kReLU), elu = eval(Activation::kELU),
                        mish = eval(Activation::kMish);
  EXPECT_EQ(relu(0), 0.0);
  EXPECT_EQ(relu(2), 0.5);
  EXPECT_DOUBLE_EQ(elu(0), std::expm1(-1.0));
  EXPECT_EQ(elu(3), 25.0);
  for (int i = 0; i < 4; ++i) {
    const double v = x(i);
    EXPECT_NEAR(mish(i), v * std::tanh(std::log1p(std::exp(v))), 1e-15 * std::max(1.0, std::abs(v)));
  }
  EXPECT_DOUBLE_EQ(eval(Activation::kTanh)(2), std::tanh(0.5));
}

TEST(NnLayers, LayerNormMatchesFiniteDifferences) {
  for (uint64_t seed : {31, 32, 33}) {
    Rng rng(seed);
    Sequential<double> net = Single(std::make_unique<LayerNorm<double>>(6));
    ExpectDerivativesMatch(&net, 2.0 * RandomMatrix(6, 3, &rng), seed);
  }
  FdOptions multi;
  multi.k = 3;
  Rng rng(34);
  Sequential<double> net = Single(std::make_unique<LayerNorm<double>>(5));
  ExpectDerivativesMatch(&net, RandomMatrix(5, 2, &rng), 34, 1e-6, multi);
}

TEST(NnLayers, LayerNormNormalizesEachColumn) {
  Rng rng(35);
  Sequential<double> net = Single(std::make_unique<LayerNorm<double>>(8));
  net.Initialize(&rng);  // gain 1, bias 0
  Sequential<double>::Workspace ws;
  const Eigen::MatrixXd y =
      net.Forward(5.0 * RandomMatrix(8, 3, &rng) + Eigen::MatrixXd::Constant(8, 3, 2.0), &ws);
  for (Index b = 0; b < 3; ++b) {
    EXPECT_NEAR(y.col(b).mean(), 0.0, 1e-12);
    EXPECT_NEAR(y.col(b).squaredNorm() / 8.0, 1.0, 1e-5);  // var / (var + eps)
  }
  EXPECT_THAT(net.parameter_tensors()[0].name, ::testing::StrEq("0.weight"));
}

TEST(NnLayers, DropoutTrainingMatchesFiniteDifferencesWithItsMask) {
  Rng rng(41);
  Sequential<double> net;
  net.Add(std::make_unique<Linear<double>>(4, 6)).Add(std::make_unique<Dropout<double>>(6, 0.4));
  FdOptions train;
  train.training = true;
  ExpectDerivativesMatch(&net, RandomMatrix(4, 3, &rng), 41, 1e-6, train);
  train.k = 2;
  ExpectDerivativesMatch(&net, RandomMatrix(4, 3, &rng), 42, 1e-6, train);
}

TEST(NnLayers, DropoutDropsAndScalesInTrainingOnly) {
  Sequential<double> net = Single(std::make_unique<Dropout<double>>(1000, 0.25));
  Sequential<double>::Workspace ws;
  const Eigen::MatrixXd x = Eigen::MatrixXd::Ones(1000, 1);
  EXPECT_EQ(net.Forward(x, &ws), x);
  Rng rng(43);
  const Eigen::MatrixXd y = net.Forward(x, &ws, {true, &rng});
  const Index kept = (y.array() > 0).count();
  EXPECT_GT(kept, 700);
  EXPECT_LT(kept, 800);
  EXPECT_TRUE(((y.array() == 0) || (y.array() == 1.0 / 0.75)).all());
  Rng again(43);
  EXPECT_EQ(net.Forward(x, &ws, {true, &again}), y);  // the mask is a function of the Rng only
  EXPECT_THROW(net.Forward(x, &ws, {true, nullptr}), std::invalid_argument);
  EXPECT_THROW(Dropout<double>(3, 1.0), std::invalid_argument);
}

TEST(NnLayers, IdentityPassesEverythingThrough) {
  Rng rng(51);
  Sequential<double> net;
  net.Add(std::make_unique<Linear<double>>(3, 4)).Add(std::make_unique<Identity<double>>(4));
  ExpectDerivativesMatch(&net, RandomMatrix(3, 2, &rng), 51);
}

}  // namespace
}  // namespace difftop::nn
