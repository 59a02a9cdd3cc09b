// Diffusion Policy's denoisers (baselines/denoisers.h): the sinusoidal embedding's values, FiLM's
// definition, and finite differences (core/numdiff.h, double) of both networks with respect to the noisy
// chunk, the observation features and every parameter; the U-Net's shapes and its horizon check.
#include "baselines/denoisers.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "core/errors.h"
#include "core/numdiff.h"
#include "tests/baselines/baselines_testing.h"

namespace difftop {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

MatrixXd Random(nn::Index rows, nn::Index cols, Rng* rng) {
  MatrixXd m(rows, cols);
  for (nn::Index i = 0; i < m.size(); ++i) m.data()[i] = rng->Uniform(-1.0, 1.0);
  return m;
}

// L = <R, f(x, t, cond)>: Backward's dx, dcond and parameter gradient against finite differences.
void ExpectDenoiserGradientsMatch(Denoiser<double>* net, uint64_t seed) {
  Rng rng(seed);
  VectorXd theta = net->parameters();
  for (nn::Index i = 0; i < theta.size(); ++i) theta(i) += 0.3 * rng.Uniform(-1.0, 1.0);
  net->set_parameters(theta);
  const int batch = 3;
  MatrixXd x = Random(net->sample_dim(), batch, &rng), cond = Random(net->cond_dim(), batch, &rng);
  const std::vector<int> t = {0, 17, 99};
  Denoiser<double>::Workspace ws;
  const MatrixXd R = Random(net->sample_dim(), batch, &rng);
  auto loss = [&] { return (net->Forward(x, t, cond, &ws).array() * R.array()).sum(); };
  loss();
  MatrixXd dx, dcond;
  VectorXd grad = VectorXd::Zero(net->num_parameters());
  net->Backward(R, &ws, &dx, &dcond, &grad);
  const numdiff::Comparison cx = numdiff::Compare(dx, numdiff::Gradient(&x, loss));
  EXPECT_LT(cx.error, 1e-6) << net->kind() << ": " << cx;
  const numdiff::Comparison ccond = numdiff::Compare(dcond, numdiff::Gradient(&cond, loss));
  EXPECT_LT(ccond.error, 1e-6) << net->kind() << ": " << ccond;
  VectorXd p = net->parameters();
  const MatrixXd fd = numdiff::Gradient(&p, [&] {
    net->set_parameters(p);
    return loss();
  });
  net->set_parameters(p);
  const numdiff::Comparison cp = numdiff::Compare(grad, fd);
  EXPECT_LT(cp.error, 1e-6) << net->kind() << ": " << cp;
  // Backward accumulates, and the optional outputs may be skipped.
  loss();
  VectorXd twice = grad;
  net->Backward(R, &ws, nullptr, nullptr, &twice);
  EXPECT_LT((twice - 2 * grad).cwiseAbs().maxCoeff(), 1e-12 * std::max(1.0, grad.cwiseAbs().maxCoeff()));
}

DenoiserConfig SmallConfig(DenoiserKind kind) {
  DenoiserConfig c;
  c.kind = kind;
  c.timestep_embed_dim = 4;
  c.mlp.hidden_dims = {6, 5};
  c.unet.down_dims = {4, 6};
  c.unet.kernel_size = 3;
  c.unet.n_groups = 2;
  return c;
}

TEST(Denoisers, CachedSinusoidalEmbeddingEqualsTheDirectOneBitForBit) {
  nn::Matrix<float> table, cached, direct;
  // The table grows as larger timesteps come (3, then 99), and repeats and order do not matter.
  for (const std::vector<int>& ts : {std::vector<int>{3, 0, 3}, std::vector<int>{99, 5, 42, 0}, std::vector<int>{7}}) {
    CachedSinusoidalEmbedding<float>(ts, 16, &table, &cached);
    SinusoidalEmbedding<float>(ts, 16, &direct);
    ASSERT_EQ(cached.rows(), direct.rows());
    ASSERT_EQ(cached.cols(), direct.cols());
    EXPECT_EQ(0, std::memcmp(cached.data(), direct.data(), sizeof(float) * direct.size()));
  }
  EXPECT_EQ(table.cols(), 100);
  // A negative timestep is computed directly; a bad dim is refused as by the direct form.
  CachedSinusoidalEmbedding<float>({-4, 2}, 16, &table, &cached);
  SinusoidalEmbedding<float>({-4, 2}, 16, &direct);
  EXPECT_EQ(0, std::memcmp(cached.data(), direct.data(), sizeof(float) * direct.size()));
  EXPECT_THROW(CachedSinusoidalEmbedding<float>({1}, 5, &table, &cached), std::invalid_argument);
}

TEST(Denoisers, SinusoidalEmbeddingMatchesTheReference) {
  Eigen::MatrixXd e;
  SinusoidalEmbedding<double>({0, 7}, 8, &e);
  ASSERT_EQ(e.rows(), 8);
  ASSERT_EQ(e.cols(), 2);
  for (int i = 0; i < 4; ++i) {
    const double f = std::exp(-std::log(10000.0) * i / 3.0);
    EXPECT_DOUBLE_EQ(e(i, 0), 0.0);
    EXPECT_DOUBLE_EQ(e(4 + i, 0), 1.0);
    EXPECT_DOUBLE_EQ(e(i, 1), std::sin(7 * f));
    EXPECT_DOUBLE_EQ(e(4 + i, 1), std::cos(7 * f));
  }
  EXPECT_THROW(SinusoidalEmbedding<double>({1}, 5, &e), std::invalid_argument);
}

TEST(Denoisers, FilmScalesAndShiftsEveryStepOfAChannel) {
  // 2 steps of 3 channels, time-major.
  MatrixXd h(6, 1), sb(6, 1), y;
  h << 1, 2, 3, 4, 5, 6;
  sb << 10, 20, 30, -1, -2, -3;
  FilmForward<double>(h, sb, 3, &y);
  MatrixXd expected(6, 1);
  expected << 9, 38, 87, 39, 98, 177;
  EXPECT_EQ(y, expected);
  Rng rng(3);
  MatrixXd hr = Random(12, 2, &rng), sbr = Random(8, 2, &rng);
  const MatrixXd R = Random(12, 2, &rng);
  auto loss = [&] {
    MatrixXd out;
    FilmForward<double>(hr, sbr, 4, &out);
    return (out.array() * R.array()).sum();
  };
  MatrixXd dh, dsb;
  FilmBackward<double>(hr, sbr, R, 4, &dh, &dsb);
  const numdiff::Comparison ch = numdiff::Compare(dh, numdiff::Gradient(&hr, loss));
  EXPECT_LT(ch.error, 1e-9) << ch;
  const numdiff::Comparison csb = numdiff::Compare(dsb, numdiff::Gradient(&sbr, loss));
  EXPECT_LT(csb.error, 1e-9) << csb;
}

TEST(Denoisers, MlpMatchesFiniteDifferences) {
  for (uint64_t seed : {1, 2}) {
    Rng rng(seed);
    auto net = MakeDenoiser<double>(SmallConfig(DenoiserKind::kMlp), 3, 2, 3, &rng);
    EXPECT_EQ(net->kind(), "mlp");
    ExpectDenoiserGradientsMatch(net.get(), seed);
  }
}

TEST(Denoisers, UnetMatchesFiniteDifferences) {
  for (const auto& [dims, horizon] :
       {std::pair<std::vector<int>, int>{{4, 6}, 4}, {{4}, 3}, {{2, 4, 6}, 8}}) {
    DenoiserConfig c = SmallConfig(DenoiserKind::kUnet);
    c.unet.down_dims = dims;
    Rng rng(dims.size());
    auto net = MakeDenoiser<double>(c, horizon, 2, 3, &rng);
    EXPECT_EQ(net->kind(), "unet");
    EXPECT_EQ(net->sample_dim(), 2 * horizon);
    ExpectDenoiserGradientsMatch(net.get(), 10 + dims.size());
  }
}

TEST(Denoisers, ParametersAreNamedByModule) {
  Rng rng(4);
  auto mlp = MakeDenoiser<float>(SmallConfig(DenoiserKind::kMlp), 3, 2, 3, &rng);
  const std::vector<nn::ParameterTensor> t = mlp->parameter_tensors();
  ASSERT_FALSE(t.empty());
  EXPECT_EQ(t.front().name, "time.0.weight");
  EXPECT_EQ(t.front().shape, (std::vector<int64_t>{16, 4}));
  EXPECT_EQ(t.back().name, "out.0.bias");
  EXPECT_EQ(t.back().offset + t.back().size(), mlp->num_parameters());
  bool has_film = false;
  for (const nn::ParameterTensor& p : t) has_film = has_film || p.name == "layers.1.film.1.weight";
  EXPECT_TRUE(has_film);
  auto unet = MakeDenoiser<float>(SmallConfig(DenoiserKind::kUnet), 4, 2, 3, &rng);
  std::vector<std::string> names;
  for (const nn::ParameterTensor& p : unet->parameter_tensors()) names.push_back(p.name);
  EXPECT_THAT(names, ::testing::Contains("down.0.0.res.0.weight"));
  EXPECT_THAT(names, ::testing::Contains("down.0.downsample.0.weight"));
  EXPECT_THAT(names, ::testing::Contains("up.0.upsample.0.weight"));
  EXPECT_THAT(names, ::testing::Contains("mid.1.conv1.1.weight"));  // GroupNorm gain
  EXPECT_THAT(names, ::testing::Contains("final.3.bias"));
}

TEST(Denoisers, UnetNeedsAHorizonDivisibleByItsDownsampling) {
  // Located at the unet map of the config file.
  const DenoiserConfig c = LoadYamlString<DenoiserConfig>(
      "kind: unet\nunet:\n  down_dims: [4, 6, 8]\n  n_groups: 2\n", "d.yaml", "denoiser");
  Rng rng(5);
  const std::string e = testing::ErrorOf<ConfigError>([&] { MakeDenoiser<float>(c, 6, 2, 3, &rng); });
  EXPECT_THAT(e, ::testing::StartsWith("d.yaml:3:"));
  EXPECT_THAT(e, ::testing::HasSubstr("so it must be divisible by 4 (horizon = 6)"));
  EXPECT_EQ(MakeDenoiser<float>(c, 8, 2, 3, &rng)->sample_dim(), 16);
  EXPECT_THAT(testing::ErrorOf<ConfigError>([&] {
                LoadYamlString<DenoiserConfig>("unet: {down_dims: [4, 6], n_groups: 4}\n", "d.yaml",
                                               "denoiser");
              }),
              ::testing::HasSubstr("n_groups (4) must divide every down_dims entry"));
}

}  // namespace
}  // namespace difftop
