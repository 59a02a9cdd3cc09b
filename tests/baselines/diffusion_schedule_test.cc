// The DDPM schedule and the DDIM sampler (baselines/diffusion_schedule.h): diffusers' squaredcos_cap_v2
// values, the DDIM timesteps, and sampling with an oracle denoiser (the exact noise of a known clean
// chunk) recovering that chunk, clipped to the action box.
#include "baselines/diffusion_schedule.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "core/errors.h"
#include "tests/baselines/baselines_testing.h"

namespace difftop {
namespace {

Eigen::MatrixXf RandomMatrix(int rows, int cols, Rng* rng, double lo = -1.0, double hi = 1.0) {
  Eigen::MatrixXf m(rows, cols);
  for (int i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(rng->Uniform(lo, hi));
  return m;
}

TEST(NoiseSchedule, SquaredCosineMatchesDiffusers) {
  // Reference values: diffusers' betas_for_alpha_bar (cosine) for 100 steps, in double.
  const NoiseSchedule s(NoiseScheduleConfig{});
  ASSERT_EQ(s.betas().size(), 100u);
  EXPECT_NEAR(s.betas()[0], 0.0006312815983416931, 1e-15);
  EXPECT_NEAR(s.betas()[50], 0.03154633936072582, 1e-15);
  EXPECT_NEAR(s.betas()[98], 0.7499392803846627, 1e-13);
  EXPECT_EQ(s.betas()[99], 0.999);  // the cap
  EXPECT_NEAR(s.alphas_cumprod()[0], 0.9993687184016583, 1e-15);
  EXPECT_NEAR(s.alphas_cumprod()[50], 0.4782646329454781, 1e-14);
  EXPECT_NEAR(s.alphas_cumprod()[90], 0.019544376399434123, 1e-14);
  EXPECT_NEAR(s.alphas_cumprod()[99], 2.4285722793500615e-07, 1e-18);
}

TEST(NoiseSchedule, LinearSchedule) {
  NoiseScheduleConfig c;
  c.beta_schedule = BetaSchedule::kLinear;
  c.num_train_timesteps = 5;
  c.beta_start = 0.1;
  c.beta_end = 0.5;
  const NoiseSchedule s(c);
  EXPECT_NEAR(s.betas()[0], 0.1, 1e-15);
  EXPECT_NEAR(s.betas()[2], 0.3, 1e-15);
  EXPECT_NEAR(s.betas()[4], 0.5, 1e-15);
  EXPECT_NEAR(s.alphas_cumprod()[1], 0.9 * 0.8, 1e-15);
}

TEST(NoiseSchedule, DdimTimestepsUseLeadingSpacing) {
  const NoiseSchedule s(NoiseScheduleConfig{});
  EXPECT_EQ(s.DdimTimesteps(10), (std::vector<int>{90, 80, 70, 60, 50, 40, 30, 20, 10, 0}));
  EXPECT_EQ(s.DdimTimesteps(3), (std::vector<int>{66, 33, 0}));
  const std::vector<int> all = s.DdimTimesteps(100);
  EXPECT_EQ(all.front(), 99);
  EXPECT_EQ(all.back(), 0);
  EXPECT_THROW(s.DdimTimesteps(0), std::invalid_argument);
  EXPECT_THROW(s.DdimTimesteps(101), std::invalid_argument);
}

TEST(NoiseSchedule, AddNoiseMixesCleanSampleAndNoise) {
  const NoiseSchedule s(NoiseScheduleConfig{});
  Rng rng(1);
  const Eigen::MatrixXf x0 = RandomMatrix(6, 3, &rng), eps = RandomMatrix(6, 3, &rng);
  Eigen::MatrixXf xt;
  s.AddNoise(x0, eps, {0, 50, 99}, &xt);
  for (int b = 0; b < 3; ++b) {
    const double ab = s.alphas_cumprod()[std::vector<int>{0, 50, 99}[b]];
    const Eigen::VectorXd expected =
        std::sqrt(ab) * x0.col(b).cast<double>() + std::sqrt(1 - ab) * eps.col(b).cast<double>();
    EXPECT_LT((xt.col(b).cast<double>() - expected).cwiseAbs().maxCoeff(), 1e-6);
  }
  EXPECT_EQ(s.AddNoise(x0, eps, 50).col(1), xt.col(1));
  EXPECT_THROW(s.AddNoise(x0, eps, 100), std::out_of_range);
}

// Runs the n-step DDIM chain from x_T = noise with a denoiser that knows the clean sample x0.
Eigen::MatrixXf OracleChain(const NoiseSchedule& s, const Eigen::MatrixXf& x0, int n, double eta, Rng* rng) {
  Eigen::MatrixXf x = RandomMatrix(static_cast<int>(x0.rows()), static_cast<int>(x0.cols()), rng, -2.0, 2.0);
  for (int t : s.DdimTimesteps(n)) {
    const double ab = s.alphas_cumprod()[t];
    Eigen::MatrixXf out;
    if (s.config().prediction_type == PredictionType::kEpsilon) {
      out = (x - static_cast<float>(std::sqrt(ab)) * x0) / static_cast<float>(std::sqrt(1.0 - ab));
    } else {
      out = x0;
    }
    s.DdimStep(t, n, eta, out, &x, rng);
  }
  return x;
}

TEST(NoiseSchedule, DdimWithAnOracleDenoiserRecoversTheCleanSample) {
  Rng rng(2);
  const Eigen::MatrixXf x0 = RandomMatrix(8, 4, &rng, -0.9, 0.9);
  for (const PredictionType prediction : {PredictionType::kEpsilon, PredictionType::kSample}) {
    NoiseScheduleConfig c;
    c.prediction_type = prediction;
    const NoiseSchedule s(c);
    for (int n : {1, 10, 100}) {
      for (double eta : {0.0, 1.0}) {
        const Eigen::MatrixXf x = OracleChain(s, x0, n, eta, &rng);
        EXPECT_LT((x - x0).cwiseAbs().maxCoeff(), 2e-4) << EnumName(prediction) << " n " << n << " eta " << eta;
      }
    }
  }
}

TEST(NoiseSchedule, ClipSampleKeepsThePredictionInTheBox) {
  Rng rng(3);
  Eigen::MatrixXf x0 = RandomMatrix(4, 2, &rng);
  x0(0, 0) = 3.0f;
  x0(1, 1) = -2.5f;
  const NoiseSchedule clipped(NoiseScheduleConfig{});
  const Eigen::MatrixXf x = OracleChain(clipped, x0, 10, 0.0, &rng);
  EXPECT_NEAR(x(0, 0), 1.0f, 1e-5);
  EXPECT_NEAR(x(1, 1), -1.0f, 1e-5);
  EXPECT_NEAR(x(2, 0), x0(2, 0), 2e-4);
  NoiseScheduleConfig c;
  c.clip_sample = false;
  EXPECT_NEAR(OracleChain(NoiseSchedule(c), x0, 10, 0.0, &rng)(0, 0), 3.0f, 1e-3);
}

TEST(NoiseSchedule, DdimStepFollowsTheFormula) {
  // One step with eta = 0.5 from t = 50 of a 10-step schedule (to t' = 40), against the documented formula.
  const NoiseSchedule s(NoiseScheduleConfig{});
  Rng rng(4);
  Eigen::MatrixXf x = RandomMatrix(5, 1, &rng), out = RandomMatrix(5, 1, &rng);
  const Eigen::MatrixXf x_in = x;
  Rng noise(9), same(9);
  s.DdimStep(50, 10, 0.5, out, &x, &noise);
  const double ab = s.alphas_cumprod()[50], abp = s.alphas_cumprod()[40];
  const double sigma = 0.5 * std::sqrt((1 - abp) / (1 - ab) * (1 - ab / abp));
  for (int i = 0; i < 5; ++i) {
    const double x0 = std::clamp((x_in(i) - std::sqrt(1 - ab) * out(i)) / std::sqrt(ab), -1.0, 1.0);
    const double expected =
        std::sqrt(abp) * x0 + std::sqrt(1 - abp - sigma * sigma) * out(i) + sigma * same.Normal();
    EXPECT_NEAR(x(i), expected, 1e-5);
  }
  EXPECT_THROW(s.DdimStep(50, 10, 0.5, out, &x, nullptr), std::invalid_argument);
}

TEST(NoiseSchedule, ConfigErrorsAreLocated) {
  EXPECT_THAT(testing::ErrorOf<ConfigError>(
                  [] { LoadYamlString<NoiseScheduleConfig>("beta_schedule: cosine\n", "n.yaml", "noise"); }),
              ::testing::HasSubstr("n.yaml:1:1: 'beta_schedule' in noise = 'cosine': expected beta_schedule "
                                   "to be one of: squaredcos_cap_v2, linear"));
  EXPECT_THAT(testing::ErrorOf<ConfigError>([] {
                LoadYamlString<NoiseScheduleConfig>("beta_schedule: linear\nbeta_start: 0.5\nbeta_end: 0.1\n",
                                                    "n.yaml", "noise");
              }),
              ::testing::HasSubstr("a linear beta schedule needs 0 < beta_start <= beta_end < 1"));
}

}  // namespace
}  // namespace difftop
