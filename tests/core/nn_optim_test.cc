// Adam / AdamW against hand-computed steps, clipping, learning-rate schedules, EMA, initialization and
// normalizers.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "core/nn/init.h"
#include "core/nn/normalizer.h"
#include "core/nn/optim.h"
#include "tests/core/scratch_dir_testing.h"

namespace difftop::nn {
namespace {

using ::difftop::testing::ErrorOf;
using ::testing::HasSubstr;

TEST(NnAdam, MatchesTwoHandComputedSteps) {
  AdamConfig c;
  c.lr = 0.1;
  Adam<double> adam(2, c);
  Eigen::VectorXd p(2), g1(2), g2(2);
  p << 1.0, -2.0;
  g1 << 0.5, 0.1;
  g2 << -0.2, 0.3;
  adam.Step(g1, &p);
  // Step 1: m = 0.1 g1, v = 0.001 g1^2; m_hat = g1, v_hat = g1^2.
  EXPECT_NEAR(p(0), 1.0 - 0.1 * 0.5 / (0.5 + 1e-8), 1e-15);
  EXPECT_NEAR(p(1), -2.0 - 0.1 * 0.1 / (0.1 + 1e-8), 1e-15);
  adam.Step(g2, &p);
  // Step 2: m = 0.9 * 0.1 g1 + 0.1 g2, v = 0.999 * 0.001 g1^2 + 0.001 g2^2; bias corrections 0.19, 0.001999.
  const double m0 = 0.09 * 0.5 + 0.1 * -0.2, v0 = 0.000999 * 0.25 + 0.001 * 0.04;
  const double m1 = 0.09 * 0.1 + 0.1 * 0.3, v1 = 0.000999 * 0.01 + 0.001 * 0.09;
  const double p0 = 1.0 - 0.1 * 0.5 / (0.5 + 1e-8), p1 = -2.0 - 0.1 * 0.1 / (0.1 + 1e-8);
  EXPECT_NEAR(p(0), p0 - 0.1 * (m0 / 0.19) / (std::sqrt(v0 / 0.001999) + 1e-8), 1e-12);
  EXPECT_NEAR(p(1), p1 - 0.1 * (m1 / 0.19) / (std::sqrt(v1 / 0.001999) + 1e-8), 1e-12);
  EXPECT_EQ(adam.step(), 2);
  EXPECT_NEAR(adam.first_moment()(0), m0, 1e-15);
  EXPECT_NEAR(adam.second_moment()(1), v1, 1e-15);
}

TEST(NnAdam, WeightDecayCoupledAndDecoupled) {
  Eigen::VectorXd g(1), p(1);
  g << 0.5;
  AdamConfig c;
  c.lr = 0.1;
  c.weight_decay = 0.2;
  {
    c.kind = OptimizerKind::kAdamW;  // p *= 1 - lr wd, then the plain Adam step (m_hat / sqrt(v_hat) = sign(g))
    Adam<double> adam(1, c);
    p << 2.0;
    adam.Step(g, &p);
    EXPECT_NEAR(p(0), 2.0 * (1.0 - 0.02) - 0.1 * 0.5 / (0.5 + 1e-8), 1e-14);
  }
  {
    c.kind = OptimizerKind::kAdam;  // g += wd p = 0.5 + 0.4
    Adam<double> adam(1, c);
    p << 2.0;
    adam.Step(g, &p);
    EXPECT_NEAR(p(0), 2.0 - 0.1 * 0.9 / (0.9 + 1e-8), 1e-14);
  }
}

TEST(NnAdam, ClipsTheGlobalGradientNorm) {
  Eigen::VectorXf g(2);
  g << 3.0f, 4.0f;
  EXPECT_DOUBLE_EQ(ClipGradNorm(1.0, &g), 5.0);
  EXPECT_NEAR(g.norm(), 1.0, 1e-6);
  EXPECT_NEAR(g(0) / g(1), 0.75, 1e-6);
  Eigen::VectorXf h = g;
  EXPECT_NEAR(ClipGradNorm(0.0, &h), 1.0, 1e-6);  // 0: measure only
  EXPECT_EQ(h, g);
  AdamConfig c;
  c.grad_clip_norm = 2.0;
  Adam<float> adam(2, c);
  Eigen::VectorXf p = Eigen::VectorXf::Zero(2), big(2);
  big << 30.0f, 40.0f;
  const AdamStepInfo info = adam.Step(big, &p);
  EXPECT_DOUBLE_EQ(info.grad_norm, 50.0);
  EXPECT_NEAR(adam.first_moment().norm(), 0.1 * 2.0, 1e-6);  // m = (1 - beta1) * clipped g
}

TEST(NnSchedule, CosineWithWarmupAtKnownSteps) {
  LrScheduleConfig s;
  s.kind = LrScheduleKind::kCosine;
  s.warmup_steps = 10;
  s.total_steps = 110;
  EXPECT_EQ(LrMultiplier(s, 0), 0.0);
  EXPECT_DOUBLE_EQ(LrMultiplier(s, 5), 0.5);
  EXPECT_DOUBLE_EQ(LrMultiplier(s, 10), 1.0);
  EXPECT_NEAR(LrMultiplier(s, 60), 0.5, 1e-15);
  EXPECT_NEAR(LrMultiplier(s, 35), 0.5 * (1 + std::cos(M_PI * 0.25)), 1e-15);
  EXPECT_NEAR(LrMultiplier(s, 110), 0.0, 1e-15);
  EXPECT_NEAR(LrMultiplier(s, 500), 0.0, 1e-15);  // clamped after total_steps
  s.min_lr_ratio = 0.1;
  EXPECT_NEAR(LrMultiplier(s, 60), 0.55, 1e-15);
  EXPECT_NEAR(LrMultiplier(s, 500), 0.1, 1e-15);
  LrScheduleConfig constant;
  constant.warmup_steps = 4;
  EXPECT_DOUBLE_EQ(LrMultiplier(constant, 1), 0.25);
  EXPECT_EQ(LrMultiplier(constant, 4), 1.0);
  EXPECT_EQ(LrMultiplier(LrScheduleConfig{}, 0), 1.0);
}

TEST(NnSchedule, AdamUsesTheScheduleAndCountsSteps) {
  AdamConfig c;
  c.lr = 0.01;
  c.schedule.warmup_steps = 2;
  Adam<double> adam(1, c);
  Eigen::VectorXd p = Eigen::VectorXd::Zero(1), g = Eigen::VectorXd::Ones(1);
  EXPECT_EQ(adam.Step(g, &p).lr, 0.0);
  EXPECT_EQ(p(0), 0.0);
  EXPECT_DOUBLE_EQ(adam.Step(g, &p).lr, 0.005);
  EXPECT_DOUBLE_EQ(adam.current_lr(), 0.01);
}

TEST(NnSchedule, YamlChecksTheCosineSpan) {
  const AdamConfig ok = LoadYamlString<AdamConfig>(
      "kind: adamw\nlr: 3e-4\nweight_decay: 1e-6\nschedule: {kind: cosine, warmup_steps: 500, total_steps: "
      "10000}\n",
      "train.yaml", "optimizer");
  EXPECT_EQ(ok.kind, OptimizerKind::kAdamW);
  EXPECT_EQ(ok.schedule.kind, LrScheduleKind::kCosine);
  EXPECT_EQ(ok.schedule.total_steps, 10000);
  try {
    LoadYamlString<AdamConfig>("schedule: {kind: cosine, warmup_steps: 10}\n", "train.yaml", "optimizer");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("a cosine schedule needs total_steps > warmup_steps"));
  }
  EXPECT_THROW(LoadYamlString<AdamConfig>("kind: sgd\n", "train.yaml", "optimizer"), ConfigError);
  EXPECT_THROW(LoadYamlString<AdamConfig>("lr: 0\n", "train.yaml", "optimizer"), ConfigError);
}

TEST(NnAdam, ConfigsBuiltInCodeAreChecked) {
  auto message = [](auto f) { return ErrorOf<std::invalid_argument>(f); };
  AdamConfig c;
  c.lr = -1e-3;
  EXPECT_THAT(message([&] { Adam<float>(3, c); }),
              HasSubstr("Adam: invalid config: lr = -0.001 is out of range: expected lr > 0"));
  c = AdamConfig{};
  c.schedule.kind = LrScheduleKind::kCosine;
  c.schedule.total_steps = 5;
  c.schedule.warmup_steps = 5;
  EXPECT_THAT(message([&] { Adam<float>(3, c); }),
              HasSubstr("Adam: invalid config: in schedule: a cosine schedule needs total_steps > warmup_steps"));
  c = AdamConfig{};
  c.kind = static_cast<OptimizerKind>(4);
  EXPECT_THAT(message([&] { Adam<float>(3, c); }),
              HasSubstr("Adam: invalid config: kind = 4: not a valid value (valid: adam, adamw)"));
  EmaConfig e;
  e.min_decay = 0.5;
  e.max_decay = 0.4;
  EXPECT_THAT(message([&] { Ema<float>(Eigen::VectorXf::Zero(2), e); }),
              HasSubstr("Ema: invalid config: min_decay must not exceed max_decay"));
  LrScheduleConfig s;
  s.kind = static_cast<LrScheduleKind>(7);
  EXPECT_THAT(message([&] { LrMultiplier(s, 3); }), HasSubstr("unknown schedule kind 7"));
  EXPECT_EQ(message([&] { Adam<float>(3, AdamConfig{}); }), "");
}

TEST(NnEma, FollowsDiffusionPolicysWarmup) {
  EmaConfig c;  // inv_gamma 1, power 0.75, max 0.9999
  Eigen::VectorXd w(1), p(1);
  w << 0.0;
  Ema<double> ema(w, c);
  EXPECT_EQ(ema.decay(), 0.0);  // optimization_step 0
  p << 1.0;
  ema.Update(p);
  EXPECT_EQ(ema.weights()(0), 1.0);
  EXPECT_EQ(ema.decay(), 0.0);  // optimization_step 1: step = 0
  p << 2.0;
  ema.Update(p);
  EXPECT_EQ(ema.weights()(0), 2.0);
  const double d2 = 1.0 - std::pow(2.0, -0.75);  // optimization_step 2: step = 1
  EXPECT_DOUBLE_EQ(ema.decay(), d2);
  p << 4.0;
  ema.Update(p);
  EXPECT_DOUBLE_EQ(ema.weights()(0), d2 * 2.0 + (1.0 - d2) * 4.0);
  EXPECT_EQ(ema.optimization_step(), 3);
  ema.SetState(1000000000, ema.weights());
  EXPECT_EQ(ema.decay(), 0.9999);  // clamped to max_decay
  c.warmup = false;
  c.max_decay = 0.99;
  EXPECT_EQ(Ema<double>(w, c).decay(), 0.99);
  c.update_after_step = 5;
  c.warmup = true;
  Ema<double> late(w, c);
  late.SetState(6, w);
  EXPECT_EQ(late.decay(), 0.0);
}

TEST(NnInit, OrthogonalGivesOrthonormalColumnsOrRows) {
  Rng rng(7);
  Eigen::MatrixXd tall(8, 5), wide(3, 7);
  Orthogonal<double>(8, 5, 1.0, &rng, tall.data());
  Orthogonal<double>(3, 7, 2.0, &rng, wide.data());
  EXPECT_LT((tall.transpose() * tall - Eigen::MatrixXd::Identity(5, 5)).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((wide * wide.transpose() - 4.0 * Eigen::MatrixXd::Identity(3, 3)).cwiseAbs().maxCoeff(), 1e-12);
  Eigen::MatrixXf square(16, 16);
  Orthogonal<float>(16, 16, 1.0, &rng, square.data());
  EXPECT_LT((square.transpose() * square - Eigen::MatrixXf::Identity(16, 16)).cwiseAbs().maxCoeff(), 1e-5);
  // Deterministic in the seed.
  Rng a(9), b(9);
  Eigen::MatrixXd qa(4, 4), qb(4, 4);
  Orthogonal<double>(4, 4, 1.0, &a, qa.data());
  Orthogonal<double>(4, 4, 1.0, &b, qb.data());
  EXPECT_EQ(qa, qb);
}

TEST(NnInit, KaimingScales) {
  Rng rng(8);
  Eigen::MatrixXd u(200, 100), n(200, 100);
  KaimingUniform<double>(200, 100, 100, std::sqrt(2.0), &rng, u.data());
  KaimingNormal<double>(200, 100, 100, std::sqrt(2.0), &rng, n.data());
  const double bound = std::sqrt(2.0) * std::sqrt(3.0 / 100.0), stddev = std::sqrt(2.0) / 10.0;
  EXPECT_LE(u.cwiseAbs().maxCoeff(), bound);
  EXPECT_NEAR(std::sqrt(u.array().square().mean()), stddev,
              0.01 * stddev * 3);  // U(-b, b) has std b / sqrt(3)
  EXPECT_NEAR(std::sqrt(n.array().square().mean()), stddev, 0.03 * stddev);
  EXPECT_NEAR(n.mean(), 0.0, 0.01);
}

TEST(NnNormalizer, MinMaxMapsToPlusMinusOne) {
  Eigen::MatrixXd data(3, 4);
  data << 0.0, 2.0, 1.0, 4.0,  //
      -1.0, -1.0, -1.0, -1.0,  // constant: maps to 0
      10.0, 20.0, 30.0, 15.0;
  const Normalizer n = Normalizer::FitMinMax(data);
  const Eigen::MatrixXd y = n.Normalize(data);
  EXPECT_DOUBLE_EQ(y.row(0).minCoeff(), -1.0);
  EXPECT_DOUBLE_EQ(y.row(0).maxCoeff(), 1.0);
  EXPECT_EQ(y.row(1), Eigen::RowVector4d::Zero());
  EXPECT_NEAR(y(2, 1), 0.0, 1e-15);
  EXPECT_LT((n.Unnormalize(y) - data).cwiseAbs().maxCoeff(), 1e-12);
  const Eigen::MatrixXf yf = n.Normalize<float>(data.cast<float>());
  EXPECT_NEAR(yf(0, 3), 1.0f, 1e-6);
  EXPECT_THROW(n.Normalize(Eigen::MatrixXd(Eigen::MatrixXd::Zero(2, 1))), std::invalid_argument);
}

TEST(NnNormalizer, MeanStdStandardizes) {
  Rng rng(10);
  Eigen::MatrixXd data(2, 500);
  for (Index j = 0; j < 500; ++j) data.col(j) << rng.Normal(3.0, 2.0), rng.Normal(-1.0, 0.5);
  const Normalizer n = Normalizer::FitMeanStd(data);
  const Eigen::MatrixXd y = n.Normalize(data);
  for (Index i = 0; i < 2; ++i) {
    EXPECT_NEAR(y.row(i).mean(), 0.0, 1e-12);
    EXPECT_NEAR(y.row(i).squaredNorm() / 500.0, 1.0, 1e-12);
  }
  EXPECT_EQ(n.kind(), Normalizer::Kind::kMeanStd);
  EXPECT_EQ(ParseEnum<Normalizer::Kind>("min_max"), Normalizer::Kind::kMinMax);
  EXPECT_STREQ(EnumName(Normalizer::Kind::kMeanStd), "mean_std");
  EXPECT_FALSE(ParseEnum<Normalizer::Kind>("minmax").has_value());
}

}  // namespace
}  // namespace difftop::nn
