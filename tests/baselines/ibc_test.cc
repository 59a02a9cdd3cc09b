// Implicit BC: the energy's action gradient (Langevin) and the InfoNCE gradient match finite differences
// (core/numdiff.h), DFO and Langevin do what their contracts say (argmin of the initial population
// without iterations, descent without noise, base seeding), it overfits a tiny dataset, acting is a pure
// function of the Reset seed, save / load gives identical actions, IBC+Diffusion carries its base, and
// errors name the problem.
#include "baselines/ibc.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "learning/base_policy.h"
#include "baselines/diffusion.h"
#include "core/errors.h"
#include "core/numdiff.h"
#include "core/paths.h"
#include "tests/baselines/baselines_testing.h"
#include "tests/baselines/episode_testing.h"

namespace difftop {
namespace {

using testing::EpisodeObservations;
using testing::ErrorOf;
using testing::LoadAs;
using testing::LoadBase;
using testing::TrainAs;
using ::testing::HasSubstr;
using testing::ToyDemoOptions;
using testing::WriteToyDemos;

IbcConfig SmallConfig() {
  IbcConfig c;
  c.encoder.latent_dim = 16;
  c.encoder.state.hidden_dims = {32};
  c.encoder.image.image_size = 16;
  c.encoder.image.channels = 8;
  c.encoder.image.kernels = {3, 3};
  c.encoder.image.strides = {2, 1};
  c.encoder.image.random_shift_pad = 1;
  c.encoder.pointnet.point_dims = {16, 32};
  c.energy.hidden_dims = {64, 64};
  c.num_counter_examples = 32;
  c.dfo.samples = 512;
  c.langevin.samples = 32;
  c.langevin.iterations = 10;
  c.train.steps = 20;
  c.train.batch_size = 16;
  c.train.optimizer.schedule = {};
  c.train.log_every = 10;
  c.train.val_every = 0;
  c.train.val_fraction = 0.0;
  return c;
}

std::unique_ptr<IbcPolicy> MakePolicy(const IbcConfig& c, const std::string& mode, const DemoDataset& data) {
  return std::make_unique<IbcPolicy>(c, MakePolicyMetadata("ibc", "", mode, data, "toy_task", "name: toy_task\n"));
}

ObsBatch FirstWindow(const DemoDataset& data) {
  DemoBatch batch;
  const std::vector<SampleIndex> one = {data.train_samples()[3]};
  data.FillBatch(one, &batch);
  return batch.obs;
}

Eigen::MatrixXf UniformActions(int rows, int n, uint64_t seed) {
  Rng rng(seed);
  Eigen::MatrixXf a(rows, n);
  for (int c = 0; c < n; ++c) {
    for (int i = 0; i < rows; ++i) a(i, c) = static_cast<float>(rng.Uniform(-1.0, 1.0));
  }
  return a;
}

class IbcTest : public testing::ScratchDirTest {};

TEST_F(IbcTest, ActionGradientsMatchFiniteDifferences) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.rgb = false, .points = false});
  IbcConfig c = SmallConfig();
  c.horizon = 2;
  c.energy.activation = nn::Activation::kMish;
  const DemoDataset data(path, IbcPolicy::DatasetOptions(c, "state"));
  auto policy = MakePolicy(c, "state", data);
  const ObsBatch window = FirstWindow(data);
  const Eigen::MatrixXf a = 0.8f * UniformActions(6, 5, 1);
  const Eigen::MatrixXf g = policy->ActionGradients(window, a);
  ASSERT_EQ(g.rows(), 6);
  ASSERT_EQ(g.cols(), 5);
  // dE/da for all 5 candidates at once (30 inputs): candidate c0's energy depends on its own column only.
  const Eigen::MatrixXd J = numdiff::Jacobian(
      [&](const Eigen::VectorXd& flat) -> Eigen::VectorXd {
        const Eigen::MatrixXf actions = Eigen::Map<const Eigen::MatrixXd>(flat.data(), 6, 5).cast<float>();
        return policy->Energies(window, actions).cast<double>();
      },
      Eigen::Map<const Eigen::VectorXf>(a.data(), a.size()).cast<double>(), {.step = 1e-2});
  for (int c0 = 0; c0 < 5; ++c0) {
    for (int i = 0; i < 6; ++i) {
      const double fd = J(c0, c0 * 6 + i);
      EXPECT_NEAR(g(i, c0), fd, 2e-3 + 1e-2 * std::abs(fd)) << "candidate " << c0 << ", row " << i;
    }
  }
  EXPECT_GT(g.norm(), 1e-2f);
}

TEST_F(IbcTest, InfoNceGradientMatchesFiniteDifferences) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.rgb = false, .points = false});
  IbcConfig c = SmallConfig();
  c.encoder.state.activation = nn::Activation::kMish;
  c.energy.activation = nn::Activation::kMish;
  c.num_counter_examples = 8;
  c.temperature = 0.5;
  const DemoDataset data(path, IbcPolicy::DatasetOptions(c, "state"));
  auto policy = MakePolicy(c, "state", data);
  policy->set_normalizers(data.FitObsNormalizers(nn::Normalizer::Kind::kMeanStd));
  DemoBatch batch;
  std::vector<SampleIndex> samples(data.train_samples().begin(), data.train_samples().begin() + 6);
  data.FillBatch(samples, &batch);
  const nn::Vector<float> theta = policy->GetParameters();
  nn::Vector<float> grad = nn::Vector<float>::Zero(theta.size());
  const double loss = policy->Loss(batch, {}, &grad);
  EXPECT_DOUBLE_EQ(policy->Loss(batch, {}, nullptr), loss);
  auto loss_at = [&](const Eigen::VectorXd& t) {
    policy->SetParameters(t.cast<float>());
    return policy->Loss(batch, {}, nullptr);
  };
  Rng pick(2);
  const nn::Index ne = policy->encoder().num_parameters();
  for (int k = 0; k < 24; ++k) {
    // Half in the encoder, half in the energy network.
    const nn::Index j = k % 2 == 0 ? static_cast<nn::Index>(pick.UniformInt(ne))
                                   : ne + static_cast<nn::Index>(pick.UniformInt(theta.size() - ne));
    const double fd = numdiff::DirectionalDerivative(loss_at, theta.cast<double>(),
                                                     Eigen::VectorXd::Unit(theta.size(), j), {.step = 1e-2});
    EXPECT_NEAR(grad(j), fd, 2e-3 + 2e-2 * std::abs(fd)) << "parameter " << j;
  }
  policy->SetParameters(theta);
}

TEST_F(IbcTest, InferenceWithoutIterationsIsTheArgminOfTheInitialPopulation) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.rgb = false, .points = false});
  for (const IbcInference inference : {IbcInference::kDfo, IbcInference::kLangevin}) {
    IbcConfig c = SmallConfig();
    c.inference = inference;
    c.dfo.iterations = 0;
    c.langevin.iterations = 0;
    const DemoDataset data(path, IbcPolicy::DatasetOptions(c, "state"));
    auto policy = MakePolicy(c, "state", data);
    const ObsBatch window = FirstWindow(data);
    Rng rng(9);
    const Eigen::VectorXf best = policy->Optimize(window, &rng);
    // The population: columns of Uniform(-1, 1) draws from Rng(9), in order.
    const int n = inference == IbcInference::kDfo ? c.dfo.samples : c.langevin.samples;
    const Eigen::MatrixXf pop = UniformActions(3, n, 9);
    const Eigen::VectorXf e = policy->Energies(window, pop);
    Eigen::Index argmin = 0;
    e.minCoeff(&argmin);
    EXPECT_EQ(best, pop.col(argmin)) << EnumName(inference);
  }
}

TEST_F(IbcTest, DfoAndNoiselessLangevinLowerTheEnergy) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.rgb = false, .points = false});
  IbcConfig c = SmallConfig();
  c.energy.activation = nn::Activation::kMish;
  c.train.steps = 100;
  const DemoDataset data(path, IbcPolicy::DatasetOptions(c, "state"));
  auto policy = MakePolicy(c, "state", data);
  TrainOptions run;
  run.progress = false;
  policy->Train(data, run);
  const ObsBatch window = FirstWindow(data);
  const float uniform_min = policy->Energies(window, UniformActions(3, c.dfo.samples, 4)).minCoeff();
  Rng rng(4);
  const Eigen::VectorXf dfo = policy->Optimize(window, &rng);
  EXPECT_LT(policy->Energies(window, dfo)(0), uniform_min);
  IbcConfig lc = c;
  lc.inference = IbcInference::kLangevin;
  lc.langevin.noise_scale = 0.0;
  lc.langevin.iterations = 0;
  IbcPolicy start(lc, policy->metadata());
  start.SetParameters(policy->GetParameters());
  start.set_normalizers(policy->normalizers());
  lc.langevin.iterations = 20;
  IbcPolicy langevin(lc, policy->metadata());
  langevin.SetParameters(policy->GetParameters());
  langevin.set_normalizers(policy->normalizers());
  Rng r1(5), r2(5);
  const Eigen::VectorXf a0 = start.Optimize(window, &r1), a1 = langevin.Optimize(window, &r2);
  EXPECT_LT(policy->Energies(window, a1)(0), policy->Energies(window, a0)(0));
}

TEST_F(IbcTest, OverfitsATinyDataset) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.rgb = false, .points = false});
  IbcConfig c = SmallConfig();
  c.train.steps = 600;
  c.train.optimizer.lr = 3e-3;
  c.train.optimizer.schedule = {nn::LrScheduleKind::kCosine, 20, c.train.steps, 0.0};
  c.num_counter_examples = 64;
  c.dfo.samples = 2048;
  const DemoDataset data(path, IbcPolicy::DatasetOptions(c, "state"));
  auto policy = MakePolicy(c, "state", data);
  policy->set_normalizers(data.FitObsNormalizers(nn::Normalizer::Kind::kMeanStd));
  auto action_error = [&] {
    DemoBatch batch;
    data.FillBatch(data.train_samples(), &batch);
    double se = 0.0;
    for (int b = 0; b < batch.size(); ++b) {
      DemoBatch one;
      const std::vector<SampleIndex> sample = {batch.samples[b]};
      data.FillBatch(sample, &one);
      Rng rng(b);
      se += (policy->Optimize(one.obs, &rng) - batch.actions.col(b)).squaredNorm();
    }
    return se / static_cast<double>(batch.actions.size());
  };
  const double loss_before = EvaluateLoss(data, data.train_samples(), 64, policy.get());
  const double error_before = action_error();
  TrainOptions run;
  run.progress = false;
  policy->Train(data, run);
  const double loss_after = EvaluateLoss(data, data.train_samples(), 64, policy.get());
  const double error_after = action_error();
  // Measured: loss 4.21 -> 0.034, DFO action MSE 1.18 -> 1.9e-4.
  EXPECT_LT(loss_after, loss_before / 20) << "loss " << loss_before << " -> " << loss_after;
  EXPECT_LT(error_after, error_before / 100) << "action MSE " << error_before << " -> " << error_after;
  EXPECT_LT(error_after, 2e-3);
}

TEST_F(IbcTest, ActingIsAPureFunctionOfTheResetSeedAndSurvivesSaveLoad) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.points = false});
  for (const std::string mode : {"state", "rgb"}) {
    for (const IbcInference inference : {IbcInference::kDfo, IbcInference::kLangevin}) {
      IbcConfig c = SmallConfig();
      c.inference = inference;
      c.horizon = 2;
      c.n_action_steps = 1;
      const DemoDataset data(path, IbcPolicy::DatasetOptions(c, mode));
      auto policy = MakePolicy(c, mode, data);
      TrainOptions run;
      run.progress = false;
      policy->Train(data, run);
      const std::string dir = Path("ckpt_" + mode + EnumName(inference));
      policy->Save(dir);
      const std::unique_ptr<IbcPolicy> loaded = LoadAs<IbcPolicy>(dir);
      EXPECT_EQ(loaded->GetParameters(), policy->GetParameters());
      const std::vector<Observation> obs = EpisodeObservations(path, 1);
      auto episode = [&](Policy* p, uint64_t seed) {
        p->Reset(seed);
        std::vector<Eigen::VectorXf> actions;
        for (const Observation& o : obs) actions.push_back(p->Act(o));
        return actions;
      };
      const auto a = episode(policy.get(), 5);
      EXPECT_EQ(episode(policy.get(), 5), a) << mode << " " << EnumName(inference);
      EXPECT_EQ(episode(loaded.get(), 5), a) << mode << " " << EnumName(inference);
      EXPECT_NE(episode(policy.get(), 6), a) << mode << " " << EnumName(inference);
      for (const Eigen::VectorXf& x : a) EXPECT_LE(x.cwiseAbs().maxCoeff(), 1.0f);
      // The first action is the head of Optimize() on the first window (o_0 repeated) with Rng(seed).
      ObsBatch window;
      window.Resize(data.dims(), 1, 2);
      SetObsFrame(obs[0], data.dims(), 0, 0, &window);
      SetObsFrame(obs[0], data.dims(), 0, 1, &window);
      Rng rng(5);
      EXPECT_EQ(a[0], policy->Optimize(window, &rng).head(3)) << mode << " " << EnumName(inference);
    }
  }
}

TEST_F(IbcTest, IbcDiffusionStartsAtTheBaseChunkAndCarriesItsBase) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.episodes = 5, .rgb = false, .points = false});
  DiffusionConfig dc;
  dc.encoder.latent_dim = 8;
  dc.encoder.state.hidden_dims = {16};
  dc.denoiser.timestep_embed_dim = 8;
  dc.denoiser.mlp.hidden_dims = {32};
  dc.horizon = 4;
  dc.n_action_steps = 2;
  dc.train.steps = 5;
  dc.train.val_fraction = 0.0;
  dc.train.val_every = 0;
  {
    const DemoDataset data(path, DiffusionPolicy::DatasetOptions(dc, "state"));
    DiffusionPolicy diffusion(dc, MakePolicyMetadata("diffusion", "", "state", data, "toy_task", "name: toy_task\n"));
    TrainOptions run;
    run.progress = false;
    diffusion.Train(data, run);
    diffusion.Save(Path("diffusion"));
  }
  IbcConfig c = SmallConfig();
  c.horizon = 3;
  c.n_action_steps = 2;
  c.seed_from_base = true;
  c.base_noise_scale = 0.0;
  c.dfo.iterations = 0;
  TrainRequest request;
  request.obs_mode = "state";
  request.demos_path = path;
  request.out_dir = Path("ibc");
  request.task_name = "toy_task";
  request.task_config_yaml = "name: toy_task\n";
  request.progress = false;
  request.config_path = Path("ibc.yaml");
  std::ofstream(request.config_path) << ToYaml(c);
  request.base_dir = Path("diffusion");
  const std::unique_ptr<IbcPolicy> policy = TrainAs<IbcPolicy>(request);
  ASSERT_NE(policy->base(), nullptr);
  EXPECT_EQ(policy->base()->kind(), "diffusion");
  EXPECT_TRUE(std::filesystem::exists(Path("ibc/base/checkpoint.h5")));
  // Without noise or iterations every member of the population is the base chunk's first 3 steps.
  const std::vector<Observation> obs = EpisodeObservations(path, 0);
  const std::deque<Observation> history(obs.begin(), obs.begin() + 2);
  std::unique_ptr<ChunkedPolicy> base = LoadBase(Path("diffusion")).policy;
  base->Reset(8);
  const Eigen::MatrixXf base_chunk = base->PredictChunkFrom(history);
  policy->Reset(8);
  EXPECT_EQ(policy->PredictChunkFrom(history), base_chunk.leftCols(3).cwiseMax(-1.0f).cwiseMin(1.0f));
  // The checkpoint is self-contained and acts identically.
  std::filesystem::remove_all(Path("diffusion"));
  const std::unique_ptr<IbcPolicy> loaded = LoadAs<IbcPolicy>(Path("ibc"));
  ASSERT_NE(loaded->base(), nullptr);
  policy->Reset(3);
  loaded->Reset(3);
  for (const Observation& o : obs) EXPECT_EQ(policy->Act(o), loaded->Act(o));
  // `train --policy ibc --base D` with a config that does not say seed_from_base: the flag implies it.
  c.seed_from_base = false;
  std::ofstream(request.config_path) << ToYaml(c);
  request.base_dir = Path("ibc/base");
  request.out_dir = Path("ibc_implied");
  const std::unique_ptr<IbcPolicy> implied = TrainAs<IbcPolicy>(request);
  EXPECT_TRUE(implied->config().seed_from_base);
  ASSERT_NE(implied->base(), nullptr);
  EXPECT_EQ(implied->base()->kind(), "diffusion");
  implied->Reset(8);
  EXPECT_EQ(implied->PredictChunkFrom(history), base_chunk.leftCols(3).cwiseMax(-1.0f).cwiseMin(1.0f));
  EXPECT_THAT(ReadPolicyMetadata(CheckpointReader(CheckpointPath(Path("ibc_implied")))).policy_config_yaml,
              ::testing::HasSubstr("seed_from_base: true"));
}

TEST_F(IbcTest, ErrorsNameTheProblem) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.rgb = false, .points = false});
  TrainRequest request;
  request.obs_mode = "state";
  request.demos_path = path;
  request.out_dir = Path("out");
  request.task_name = "lift_cube";
  request.steps = 1;
  request.progress = false;
  request.config_path = Path("ibc.yaml");
  std::ofstream(request.config_path) << ToYaml(SmallConfig());
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<IbcPolicy>(request); }),
              HasSubstr("holds demonstrations of task 'toy_task', not 'lift_cube'"));
  request.task_name = "toy_task";
  request.base_dir = Path("somewhere");  // implies seed_from_base; the base must exist
  EXPECT_THAT(ErrorOf<DataError>([&] { TrainAs<IbcPolicy>(request); }), HasSubstr("somewhere/checkpoint.h5"));
  request.base_dir.clear();
  std::ofstream(request.config_path) << "seed_from_base: true\n";
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<IbcPolicy>(request); }),
              HasSubstr("ibc needs --base <checkpoint dir> of a trained base policy (bc, bc_rnn, diffusion)"));
  std::ofstream(request.config_path) << "dfo: {sample: 3}\n";
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<IbcPolicy>(request); }), HasSubstr("unknown key 'sample' in ibc.dfo"));
  std::ofstream(request.config_path) << "horizon: 2\ninference: mppi\n";
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<IbcPolicy>(request); }),
              HasSubstr("ibc.yaml:2:1: 'inference' in ibc = 'mppi'"));
  EXPECT_THAT(ErrorOf<DataError>([&] { LoadAs<IbcPolicy>(Path("nowhere")); }), HasSubstr("checkpoint.h5"));
}

TEST(IbcConfig, ShippedConfigsLoad) {
  const IbcConfig c = LoadYamlFile<IbcConfig>(Policies().DefaultConfigPath("ibc"), "ibc");
  EXPECT_EQ(c.num_counter_examples, 256);
  EXPECT_EQ(c.dfo.samples, 16384);
  EXPECT_EQ(c.dfo.iterations, 3);
  EXPECT_EQ(c.train.optimizer.schedule.total_steps, c.train.steps);
  EXPECT_EQ(ToYaml(c), ToYaml(IbcConfig{}));
  const IbcConfig d = LoadYamlFile<IbcConfig>(RepoRoot() + "/baselines/configs/ibc_diffusion.yaml", "ibc");
  EXPECT_TRUE(d.seed_from_base);
  EXPECT_EQ(d.horizon, 16);
  EXPECT_EQ(d.n_action_steps, 8);
  const DiffusionConfig base;
  EXPECT_EQ(d.n_obs, base.n_obs);
  EXPECT_LE(d.horizon, base.horizon);
}

}  // namespace
}  // namespace difftop
