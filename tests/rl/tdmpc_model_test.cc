// TD-MPC's losses: the analytic gradients of the model loss (through the unrolled dynamics, reward, both
// critics and the encoder) and of the pi loss match central finite differences; the targets carry no
// gradient; the parameter groups round-trip.
#include "rl/tdmpc_model.h"

#include <gtest/gtest.h>

#include "core/nn/sequential.h"
#include "core/numdiff.h"
#include "tests/rl/rl_testing.h"

namespace difftop {
namespace {

TdmpcConfig TinyConfig() {
  TdmpcConfig c;
  c.encoder.latent_dim = 4;
  c.encoder.state.hidden_dims = {5};
  c.encoder.state.activation = nn::Activation::kELU;
  c.mlp_dim = 6;
  c.horizon = 3;
  return c;
}

// B sequences of the config's horizon from PointEnv episodes with random actions.
SequenceBatch PointBatch(int batch_size, int horizon, uint64_t seed) {
  testing::PointEnv env(8);
  ReplayBuffer buffer(env.dims(), 2, 1000);
  Rng rng(seed);
  for (int e = 0; e < 3; ++e) {
    RlEpisode ep;
    std::vector<Observation> frames{env.Reset(e)};
    ep.actions.resize(2, 8);
    ep.rewards.resize(8);
    for (int t = 0; t < 8; ++t) {
      ep.actions.col(t) = Eigen::Vector2f(rng.Uniform(-1, 1), rng.Uniform(-1, 1));
      RlStep s = env.Step(ep.actions.col(t));
      ep.rewards(t) = static_cast<float>(s.reward);
      frames.push_back(s.observation);
    }
    ep.obs.Resize(env.dims(), 9, 1);
    for (int k = 0; k <= 8; ++k) SetObsFrame(frames[k], env.dims(), k, 0, &ep.obs);
    buffer.Add(std::move(ep));
  }
  SequenceBatch batch;
  buffer.Sample(batch_size, horizon, &rng, &batch);
  return batch;
}

// A model with every parameter random (the zero-initialized last layers would hide gradients).
TdmpcModel<double> RandomModel(uint64_t seed) {
  Rng rng(seed);
  TdmpcModel<double> model(TinyConfig(), "state", testing::PointEnv().dims(), 2, &rng);
  auto randomize = [&](Eigen::VectorXd v) {
    for (Eigen::Index i = 0; i < v.size(); ++i) v(i) = rng.Normal(0.0, 0.4);
    return v;
  };
  model.set_model_parameters(randomize(model.model_parameters()));
  model.set_pi_parameters(randomize(model.pi_parameters()));
  model.set_target_parameters(randomize(model.target_parameters()));
  return model;
}

TEST(TdmpcModel, ModelLossGradientMatchesFiniteDifferences) {
  TdmpcModel<double> model = RandomModel(1);
  const SequenceBatchT<double> batch = testing::ToDouble(PointBatch(5, 3, 2));
  TdmpcModel<double>::Targets targets;
  Rng rng(3);
  model.ComputeTargets(batch, &rng, &targets);
  Eigen::VectorXd grad = Eigen::VectorXd::Zero(model.model_parameters().size());
  const TdmpcLosses loss = model.ModelLoss(batch, targets, nullptr, &grad, nullptr);
  EXPECT_GT(loss.consistency, 0.0);
  EXPECT_GT(loss.reward, 0.0);
  EXPECT_GT(loss.value, 0.0);
  EXPECT_NEAR(loss.total, loss.consistency + loss.reward + loss.value, 1e-12);
  const Eigen::VectorXd theta = model.model_parameters();
  const Eigen::VectorXd fd = numdiff::GradientOf(
      [&](const Eigen::VectorXd& x) {
        model.set_model_parameters(x);
        return model.ModelLoss(batch, targets, nullptr, nullptr, nullptr).total;
      },
      theta);
  const numdiff::Comparison c = numdiff::Compare(grad, fd);
  EXPECT_LT(c.error, 1e-6) << c;
  EXPECT_GT(grad.norm(), 1e-3);
}

TEST(TdmpcModel, EachLossTermHasItsGradient) {
  // With only one coefficient on, the gradient still matches: the terms are wired separately.
  for (int term = 0; term < 3; ++term) {
    TdmpcConfig config = TinyConfig();
    config.consistency_coef = term == 0 ? 1.0 : 0.0;
    config.reward_coef = term == 1 ? 1.0 : 0.0;
    config.value_coef = term == 2 ? 1.0 : 0.0;
    Rng rng(4);
    TdmpcModel<double> model(config, "state", testing::PointEnv().dims(), 2, &rng);
    Eigen::VectorXd theta = model.model_parameters();
    for (Eigen::Index i = 0; i < theta.size(); ++i) theta(i) = rng.Normal(0.0, 0.4);
    model.set_model_parameters(theta);
    const SequenceBatchT<double> batch = testing::ToDouble(PointBatch(4, 3, 5));
    TdmpcModel<double>::Targets targets;
    model.ComputeTargets(batch, &rng, &targets);
    Eigen::VectorXd grad = Eigen::VectorXd::Zero(theta.size());
    model.ModelLoss(batch, targets, nullptr, &grad, nullptr);
    const Eigen::VectorXd fd = numdiff::GradientOf(
        [&](const Eigen::VectorXd& x) {
          model.set_model_parameters(x);
          return model.ModelLoss(batch, targets, nullptr, nullptr, nullptr).total;
        },
        theta);
    EXPECT_LT(numdiff::Compare(grad, fd).error, 1e-6)
        << "term " << term << ": " << numdiff::Compare(grad, fd);
  }
}

TEST(TdmpcModel, TdErrorsAreEachSequencesDiscountedCriticErrors) {
  // The priorities of prioritized replay: sum_t rho^t (|Q1 - y_t| + |Q2 - y_t|) along the unrolled latents.
  TdmpcModel<double> model = RandomModel(2);
  const SequenceBatchT<double> batch = testing::ToDouble(PointBatch(5, 3, 2));
  TdmpcModel<double>::Targets targets;
  Rng rng(3);
  model.ComputeTargets(batch, &rng, &targets);
  const TdmpcLosses loss = model.ModelLoss(batch, targets, nullptr, nullptr, nullptr);
  ASSERT_EQ(loss.td_error.size(), 5);
  Eigen::MatrixXd z, z_next, r;
  model.Encode(batch.obs[0], {}, &z);
  Eigen::VectorXd expected = Eigen::VectorXd::Zero(5);
  nn::Sequential<double>::Workspace ws1, ws2;
  double rho_t = 1.0;
  for (int t = 0; t < 3; ++t, rho_t *= model.config().rho) {
    Eigen::MatrixXd x(z.rows() + 2, 5);
    x << z, batch.actions[t];
    const Eigen::MatrixXd q1 = model.q1().Forward(x, &ws1), q2 = model.q2().Forward(x, &ws2);
    for (int b = 0; b < 5; ++b) {
      expected(b) +=
          rho_t * (std::abs(q1(0, b) - targets.td[t](0, b)) + std::abs(q2(0, b) - targets.td[t](0, b)));
    }
    model.Next(z, batch.actions[t], &z_next, &r);
    z = z_next;
  }
  EXPECT_LT((loss.td_error - expected).norm(), 1e-12 * expected.norm());
  EXPECT_GT(expected.minCoeff(), 0.0);
}

TEST(TdmpcModel, ImportanceWeightsScaleEachSequencesTermsAndTheGradientFollows) {
  TdmpcModel<double> model = RandomModel(4);
  SequenceBatchT<double> batch = testing::ToDouble(PointBatch(5, 3, 6));
  TdmpcModel<double>::Targets targets;
  Rng rng(5);
  model.ComputeTargets(batch, &rng, &targets);
  const TdmpcLosses plain = model.ModelLoss(batch, targets, nullptr, nullptr, nullptr);
  // Weighted by one-hot weights, the sequences' losses sum to the unweighted loss; any weights give the
  // weighted sum of those, and leave the TD errors alone.
  Eigen::MatrixXd w(1, 5);
  w << 0.2, 1.0, 0.5, 0.9, 0.35;
  double sum = 0.0, weighted_sum = 0.0;
  for (int b = 0; b < 5; ++b) {
    batch.weights = Eigen::MatrixXd::Zero(1, 5);
    batch.weights(0, b) = 1.0;
    const double l = model.ModelLoss(batch, targets, nullptr, nullptr, nullptr).total;
    sum += l;
    weighted_sum += w(0, b) * l;
  }
  EXPECT_NEAR(sum, plain.total, 1e-12 * plain.total);
  batch.weights = w;
  Eigen::VectorXd grad = Eigen::VectorXd::Zero(model.model_parameters().size());
  const TdmpcLosses weighted = model.ModelLoss(batch, targets, nullptr, &grad, nullptr);
  EXPECT_NEAR(weighted.total, weighted_sum, 1e-12 * weighted_sum);
  EXPECT_NEAR(weighted.total, weighted.consistency + weighted.reward + weighted.value, 1e-12);
  EXPECT_LT((weighted.td_error - plain.td_error).norm(), 1e-15);
  const Eigen::VectorXd fd = numdiff::GradientOf(
      [&](const Eigen::VectorXd& x) {
        model.set_model_parameters(x);
        return model.ModelLoss(batch, targets, nullptr, nullptr, nullptr).total;
      },
      model.model_parameters());
  const numdiff::Comparison c = numdiff::Compare(grad, fd);
  EXPECT_LT(c.error, 1e-6) << c;
  batch.weights = Eigen::MatrixXd::Ones(2, 5);
  EXPECT_THROW(model.ModelLoss(batch, targets, nullptr, nullptr, nullptr), std::invalid_argument);
}

TEST(TdmpcModel, PiLossGradientMatchesFiniteDifferences) {
  TdmpcModel<double> model = RandomModel(6);
  Rng rng(7);
  const int N = 9;
  Eigen::MatrixXd Z(model.latent_dim(), N), weights(1, N);
  for (Eigen::Index i = 0; i < Z.size(); ++i) Z.data()[i] = rng.Normal();
  for (int n = 0; n < N; ++n) weights(0, n) = 0.1 * (1 + n % 3);
  const Eigen::MatrixXd noise = model.DrawNoise(N, 0.05, &rng);
  Eigen::VectorXd grad = Eigen::VectorXd::Zero(model.pi_parameters().size());
  model.PiLoss(Z, weights, noise, &grad);
  const Eigen::VectorXd fd = numdiff::GradientOf(
      [&](const Eigen::VectorXd& x) {
        model.set_pi_parameters(x);
        return model.PiLoss(Z, weights, noise, nullptr);
      },
      model.pi_parameters());
  const numdiff::Comparison c = numdiff::Compare(grad, fd);
  EXPECT_LT(c.error, 1e-6) << c;
  EXPECT_GT(grad.norm(), 1e-3);
}

TEST(TdmpcModel, ParameterGroupsRoundTripAndTargetsStartAsCopies) {
  Rng rng(8);
  TdmpcModel<float> model(TinyConfig(), "state", testing::PointEnv().dims(), 2, &rng);
  EXPECT_EQ(model.latent_dim(), 4 + 3);
  EXPECT_EQ(model.target_parameters(), model.target_source_parameters());
  nn::Index total = 0;
  for (const nn::ParameterTensor& t : model.model_tensors()) total += t.size();
  EXPECT_EQ(total, model.model_parameters().size());
  EXPECT_EQ(model.model_tensors().front().name, "encoder.0.weight");
  Eigen::VectorXf theta = model.model_parameters();
  theta.setConstant(0.25f);
  model.set_model_parameters(theta);
  EXPECT_EQ(model.model_parameters(), theta);
  EXPECT_NE(model.target_parameters(), model.target_source_parameters());
  EXPECT_THROW(model.set_model_parameters(Eigen::VectorXf(3)), std::invalid_argument);
}

TEST(TdmpcModel, ImageObservationsBuildTheCnnEncoder) {
  ObsDims dims;
  dims.proprio_dim = 6;
  dims.cameras = {{"front", 16, 16}};
  TdmpcConfig config = TinyConfig();
  config.encoder.image.image_size = 16;
  config.encoder.image.channels = 4;
  Rng rng(9);
  TdmpcModel<float> model(config, "rgb", dims, 3, &rng);
  ObsBatch obs;
  obs.Resize(dims, 2, 1);
  obs.proprio.setZero();
  for (uint8_t& b : obs.rgb[0]) b = 100;
  Eigen::MatrixXf z;
  model.Encode(obs, {}, &z);
  EXPECT_EQ(z.rows(), model.latent_dim());
  EXPECT_EQ(z.cols(), 2);
  EXPECT_THROW(TdmpcModel<float>(config, "pointcloud", dims, 3, &rng), std::invalid_argument);
}

}  // namespace
}  // namespace difftop
