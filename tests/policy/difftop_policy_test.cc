// DiffTOP as a policy: the gradient of its whole training loss (BC through the solver + latent
// consistency + KL, into encoder, dynamics, cost and posterior) against a finite difference of the loss,
// learning on toy data, save / load with a copied base, the three initializers, and the numerical
// fallback.
#include "policy/difftop_policy.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "learning/base_policy.h"
#include "baselines/bc.h"
#include "baselines/bc_rnn.h"
#include "core/errors.h"
#include "core/numdiff.h"
#include "core/parallel.h"
#include "tests/baselines/baselines_testing.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;
using testing::DiffTopConfigPath;
using testing::LoadAs;
using testing::LoadBase;
using testing::TrainAs;

DiffTopConfig SmallConfig() {
  DiffTopConfig c;
  c.encoder.latent_dim = 8;
  c.encoder.state.hidden_dims = {16};
  c.model.horizon = 3;
  c.model.residual_dim = 4;
  c.model.cvae_dim = 2;
  c.model.dynamics.hidden_dims = {16};
  c.model.dynamics.activation = nn::Activation::kTanh;
  c.model.cost.hidden_dims = {16};
  c.model.cost.activation = nn::Activation::kTanh;
  c.posterior.hidden_dims = {16};
  c.n_obs = 2;
  c.n_action_steps = 2;
  c.init = DiffTopInit::kZero;
  c.threads = 2;
  c.train.steps = 150;
  c.train.batch_size = 8;
  c.train.val_fraction = 0.0;
  c.train.log_every = 50;
  c.train.val_every = 0;
  return c;
}

PolicyMetadata Metadata(const DemoDataset& data) {
  PolicyMetadata m;
  m.observation_mode = "state";
  m.obs_dims = data.dims();
  m.action_dim = data.action_dim();
  m.task_name = "toy_task";
  m.task_config_yaml = "name: toy_task\n";
  return m;
}

class DiffTopPolicyTest : public testing::ScratchDirTest {
 protected:
  void SetUp() override {
    ScratchDirTest::SetUp();
    demos_ = Path("toy.h5");
    testing::WriteToyDemos(demos_);
  }
  std::string demos_;
};

// The loss's directional derivative along random directions against central differences (core/numdiff.h;
// float, so a moderate step), with the unrolled backward and fixed damping: the exact derivative of the
// 6-iteration solve. The latent-consistency targets stopgrad(h(o_{t+k})) are constants of the gradient by
// design, so directions that move the encoder are checked with w_dyn = 0 and the dynamics term with the
// encoder held fixed.
void CheckLossGradient(const std::string& demos, double w_dyn, bool move_encoder) {
  DiffTopConfig c = SmallConfig();
  c.solver.max_iterations = 6;
  c.solver.adaptive_damping = false;
  c.solver.damping = 3.0;
  c.backward.mode = BackwardMode::kUnroll;
  c.w_kl = 0.1;
  c.w_dyn = w_dyn;
  const DemoDataset data(demos, DiffTopPolicy::DatasetOptions(c, "state"));
  DiffTopPolicy policy(c, Metadata(data));
  policy.set_normalizers(data.FitObsNormalizers(nn::Normalizer::Kind::kMeanStd));
  DemoBatch batch;
  data.FillBatch(std::span(data.train_samples()).subspan(0, 6), &batch, /*with_next_obs=*/true);
  auto loss = [&](const nn::Vector<float>& theta, nn::Vector<float>* grad) {
    policy.SetParameters(theta);
    Rng rng(4);  // the same CVAE noise in every evaluation
    return policy.Loss(batch, {true, &rng}, grad);
  };
  const nn::Vector<float> theta = policy.GetParameters();
  nn::Vector<float> grad = nn::Vector<float>::Zero(theta.size());
  loss(theta, &grad);
  if (w_dyn > 0) {
    EXPECT_GT(policy.LastLossTerms().at("dyn"), 0.0);
  }
  EXPECT_GT(policy.LastLossTerms().at("kl"), 0.0);
  const std::vector<nn::ParameterTensor> tensors = policy.parameter_tensors();
  nn::Index encoder_size = 0;
  for (const nn::ParameterTensor& t : tensors) {
    if (t.name.rfind("encoder.", 0) == 0) encoder_size = std::max(encoder_size, t.offset + t.size());
  }
  auto loss_at = [&](const Eigen::VectorXd& t) { return loss(t.cast<float>(), nullptr); };
  Rng rng(9);
  for (int trial = 0; trial < 3; ++trial) {
    nn::Vector<float> d(theta.size());
    for (int i = 0; i < d.size(); ++i) d[i] = static_cast<float>(rng.Normal());
    if (!move_encoder) d.head(encoder_size).setZero();
    d /= d.norm();
    const double fd = numdiff::DirectionalDerivative(loss_at, theta.cast<double>(), d.cast<double>(), {.step = 1e-2});
    const double analytic = grad.dot(d);
    EXPECT_NEAR(analytic, fd, 0.01 * std::max(1e-3, std::abs(fd))) << "direction " << trial;
  }
}

TEST_F(DiffTopPolicyTest, LossGradientMatchesFiniteDifferencesEverywhere) {
  CheckLossGradient(demos_, /*w_dyn=*/0.0, /*move_encoder=*/true);
}

TEST_F(DiffTopPolicyTest, LossGradientWithLatentConsistencyMatchesFiniteDifferences) {
  CheckLossGradient(demos_, /*w_dyn=*/1.0, /*move_encoder=*/false);
}

TEST_F(DiffTopPolicyTest, TrainingLowersTheLossOnToyData) {
  DiffTopConfig c = SmallConfig();
  c.model.cvae_dim = 0;
  c.train.steps = 200;
  c.train.optimizer.lr = 3e-3;
  const DemoDataset data(demos_, DiffTopPolicy::DatasetOptions(c, "state"));
  DiffTopPolicy policy(c, Metadata(data));
  TrainOptions run;
  run.progress = false;
  const TrainSummary s = policy.Train(data, run);
  EXPECT_LT(s.final_train_loss, s.first_loss / 10) << s.first_loss << " -> " << s.final_train_loss;
  EXPECT_LT(policy.LastLossTerms().at("bc"), 0.05);
  EXPECT_EQ(policy.training_failures(), 0);
}

TEST_F(DiffTopPolicyTest, SaveLoadWithACopiedBaseActsIdentically) {
  testing::TrainToyBc(demos_, Path("bc"), 20);
  TrainOptions run;
  run.progress = false;

  DiffTopConfig c = SmallConfig();
  c.init = DiffTopInit::kBase;
  c.train.steps = 20;
  const DemoDataset data(demos_, DiffTopPolicy::DatasetOptions(c, "state"));
  DiffTopPolicy policy(c, Metadata(data), LoadBase(Path("bc")));
  policy.Train(data, run);
  policy.Save(Path("difftop"));
  ASSERT_TRUE(std::filesystem::exists(Path("difftop/base/checkpoint.h5")));
  const std::unique_ptr<DiffTopPolicy> loaded = LoadAs<DiffTopPolicy>(Path("difftop"));
  EXPECT_EQ(loaded->GetParameters(), policy.GetParameters());
  const DemoEpisode ep = ReadDemoEpisode(demos_, 1);
  for (uint64_t seed : {3, 4}) {
    policy.Reset(seed);
    loaded->Reset(seed);
    for (int64_t t = 0; t < ep.num_samples(); ++t) {
      Observation o;
      o.proprio = Eigen::Map<const Eigen::VectorXf>(ep.obs.at("agent_pos").f32.data() + t * 6, 6);
      o.state = Eigen::Map<const Eigen::VectorXf>(ep.obs.at("object").f32.data() + t * 4, 4);
      const Eigen::VectorXf a = policy.Act(o), b = loaded->Act(o);
      EXPECT_EQ(a, b);
      EXPECT_LE(a.cwiseAbs().maxCoeff(), 1.0f);
    }
  }
  EXPECT_EQ(policy.stats().numerical_failures, 0);
  EXPECT_GT(policy.stats().predictions, 0);
}

// DiffTOP+BC-RNN: a recurrent base with one action per step; DiffTOP (horizon 1) re-plans every step and
// resets the base with each episode, so a reloaded copy acts identically episode after episode.
TEST_F(DiffTopPolicyTest, RecurrentBaseIsResetAndQueriedOncePerStep) {
  BcRnnConfig rnn_config;
  rnn_config.encoder.latent_dim = 8;
  rnn_config.encoder.state.hidden_dims = {16};
  rnn_config.rnn.hidden_dim = 8;
  rnn_config.rnn.num_layers = 1;
  rnn_config.seq_len = 4;  // episodes of 6 steps: without a reset, the next one would start mid-window
  rnn_config.train.steps = 5;
  rnn_config.train.val_fraction = 0.0;
  rnn_config.train.val_every = 0;
  const DemoDataset rnn_data(demos_, BcRnnPolicy::DatasetOptions(rnn_config, "state"));
  BcRnnPolicy rnn(rnn_config, MakePolicyMetadata("bc_rnn", "", "state", rnn_data, "toy_task", "name: toy_task\n"));
  TrainOptions run;
  run.progress = false;
  rnn.Train(rnn_data, run);
  rnn.Save(Path("bc_rnn"));

  DiffTopConfig c = SmallConfig();
  const DiffTopConfig shipped = LoadYamlFile<DiffTopConfig>(DiffTopConfigPath("difftop_bc_rnn"), "difftop");
  c.model.horizon = shipped.model.horizon;
  c.n_action_steps = shipped.n_action_steps;
  c.init = DiffTopInit::kBase;
  c.train.steps = 10;
  const DemoDataset data(demos_, DiffTopPolicy::DatasetOptions(c, "state"));
  DiffTopPolicy policy(c, Metadata(data), LoadBase(Path("bc_rnn")));
  policy.Train(data, run);
  policy.Save(Path("difftop"));
  const std::unique_ptr<DiffTopPolicy> loaded = LoadAs<DiffTopPolicy>(Path("difftop"));
  const DemoEpisode ep = ReadDemoEpisode(demos_, 0);
  std::vector<Eigen::VectorXf> first;
  for (int round = 0; round < 2; ++round) {
    policy.Reset(7);
    loaded->Reset(7);
    for (int64_t t = 0; t < ep.num_samples(); ++t) {
      Observation o;
      o.proprio = Eigen::Map<const Eigen::VectorXf>(ep.obs.at("agent_pos").f32.data() + t * 6, 6);
      o.state = Eigen::Map<const Eigen::VectorXf>(ep.obs.at("object").f32.data() + t * 4, 4);
      const Eigen::VectorXf a = policy.Act(o);
      EXPECT_EQ(a, loaded->Act(o));
      if (round == 0) first.push_back(a);
      if (round == 1) {
        EXPECT_EQ(a, first[t]) << "step " << t << ": the base was not reset";
      }
    }
  }
  EXPECT_EQ(policy.stats().predictions, 2 * ep.num_samples());
}

TEST_F(DiffTopPolicyTest, InitializersGiveTheirChunks) {
  DiffTopConfig c = SmallConfig();
  const DemoDataset data(demos_, DiffTopPolicy::DatasetOptions(c, "state"));
  DemoBatch batch;
  data.FillBatch(std::span(data.train_samples()).subspan(0, 4), &batch);
  DiffTopPolicy zero(c, Metadata(data));
  Rng rng(1);
  EXPECT_EQ(zero.InitialChunks(batch.obs, nullptr, &rng).cwiseAbs().maxCoeff(), 0.0f);
  c.init = DiffTopInit::kGaussian;
  c.init_std = 0.5;
  DiffTopPolicy gauss(c, Metadata(data));
  Rng a(2), b(2);
  const Eigen::MatrixXf g1 = gauss.InitialChunks(batch.obs, nullptr, &a), g2 = gauss.InitialChunks(batch.obs, nullptr, &b);
  EXPECT_EQ(g1, g2);  // a pure function of the Rng
  EXPECT_GT(g1.cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_LE(g1.cwiseAbs().maxCoeff(), 1.0f);
  EXPECT_NEAR(std::sqrt(g1.squaredNorm() / g1.size()), 0.5, 0.2);
}

TEST_F(DiffTopPolicyTest, NumericalFailureFallsBackToTheInitialChunkAndIsCounted) {
  DiffTopConfig c = SmallConfig();
  const DemoDataset data(demos_, DiffTopPolicy::DatasetOptions(c, "state"));
  DiffTopPolicy policy(c, Metadata(data));
  nn::Vector<float> theta = policy.GetParameters();
  theta.setConstant(std::numeric_limits<float>::quiet_NaN());
  policy.SetParameters(theta);
  policy.Reset(0);
  Observation o;
  o.proprio = Eigen::VectorXf::Zero(6);
  o.state = Eigen::VectorXf::Zero(4);
  const Eigen::VectorXf a = policy.Act(o);
  EXPECT_EQ(a, Eigen::VectorXf::Zero(3));  // the zero initializer's chunk
  EXPECT_EQ(policy.stats().numerical_failures, 1);
  EXPECT_THAT(policy.stats().last_failure, HasSubstr("non-finite"));
}

TEST_F(DiffTopPolicyTest, TrainRequestErrors) {
  TrainRequest r;
  r.obs_mode = "state";
  r.demos_path = demos_;
  r.config_path = DiffTopConfigPath();
  EXPECT_THAT(testing::ErrorOf<ConfigError>([&] { TrainAs<DiffTopPolicy>(r); }), HasSubstr("needs --base"));
  r.config_path = DiffTopConfigPath("difftop_zero_init");
  r.base_dir = "runs/bc";
  EXPECT_THAT(testing::ErrorOf<ConfigError>([&] { TrainAs<DiffTopPolicy>(r); }),
              HasSubstr("--base: difftop with init: zero takes no base policy"));
  r.base_dir.clear();
  EXPECT_THAT(testing::ErrorOf<ConfigError>([&] {
                LoadYamlString<DiffTopConfig>("model: {form: scalar_chunk}\nw_dyn: 1\n", "x.yaml", "difftop");
              }),
              HasSubstr("set w_dyn: 0"));
  EXPECT_THAT(testing::ErrorOf<ConfigError>([&] {
                LoadYamlString<DiffTopConfig>("init: residual\n", "x.yaml", "difftop");
              }),
              HasSubstr("expected init to be one of: base, zero, gaussian"));
}

// dyn_steps = 1 keeps only the first consistency term: the same value as all H terms with a discount of
// 0 (0^0 = 1 weights the first, every later one gets 0), so the selected targets are the first windows.
TEST_F(DiffTopPolicyTest, FewerConsistencyStepsUseTheFirstTargets) {
  auto dyn_term = [&](int dyn_steps, double discount) {
    DiffTopConfig c = SmallConfig();
    c.model.cvae_dim = 0;
    c.w_dyn = 1.0;
    c.dyn_steps = dyn_steps;
    c.dyn_discount = discount;
    const DemoDataset data(demos_, DiffTopPolicy::DatasetOptions(c, "state"));
    DiffTopPolicy policy(c, Metadata(data));
    DemoBatch batch;
    data.FillBatch(std::span(data.train_samples()).subspan(0, 6), &batch, /*with_next_obs=*/true);
    Rng rng(4);
    policy.Loss(batch, {false, &rng}, nullptr);
    return policy.LastLossTerms().at("dyn");
  };
  const double first_only = dyn_term(1, 0.9);
  EXPECT_GT(first_only, 0.0);
  EXPECT_DOUBLE_EQ(first_only, dyn_term(0, 0.0));
  EXPECT_GT(dyn_term(2, 0.9), first_only);
  EXPECT_DOUBLE_EQ(dyn_term(3, 0.9), dyn_term(0, 0.9));  // horizon 3: all steps
}

// One training step (the whole loss with the CVAE and latent consistency, and its gradient) is bit-identical
// whatever the threads: the process's pool at 1 and 2 threads (threads: 0), an explicit 2 and 3 (threads
// started for the call) and 1. The batch has more problems than the batch optimizer's tasks hold, so the
// per-task gradient sums are reduced.
TEST_F(DiffTopPolicyTest, TrainingStepIsBitIdenticalForOneAndTwoThreads) {
  struct Step {
    double loss;
    nn::Vector<float> grad;
  };
  auto step = [&](int config_threads, int compute_threads) {
    DiffTopConfig c = SmallConfig();
    c.threads = config_threads;
    c.w_kl = 0.1;
    SetComputeThreads(compute_threads);
    const DemoDataset data(demos_, DiffTopPolicy::DatasetOptions(c, "state"));
    DiffTopPolicy policy(c, Metadata(data));
    policy.set_normalizers(data.FitObsNormalizers(nn::Normalizer::Kind::kMeanStd));
    DemoBatch batch;
    data.FillBatch(std::span(data.train_samples()).subspan(0, 11), &batch, /*with_next_obs=*/true);
    Step s;
    s.grad = nn::Vector<float>::Zero(policy.GetParameters().size());
    Rng rng(4);
    s.loss = policy.Loss(batch, {true, &rng}, &s.grad);
    EXPECT_GT(policy.LastLossTerms().at("dyn"), 0.0);
    SetComputeThreads(1);
    return s;
  };
  const Step serial = step(0, 1);
  ASSERT_GT(serial.grad.cwiseAbs().maxCoeff(), 0.0f);
  for (const auto& [config_threads, compute_threads] : {std::pair{0, 2}, {2, 2}, {2, 1}, {3, 2}, {1, 2}}) {
    const Step s = step(config_threads, compute_threads);
    EXPECT_EQ(s.loss, serial.loss) << "threads " << config_threads << ", compute threads " << compute_threads;
    EXPECT_TRUE(s.grad == serial.grad) << "threads " << config_threads << ", compute threads " << compute_threads
                                       << ": max difference " << (s.grad - serial.grad).cwiseAbs().maxCoeff();
  }
}

// magnitude_reference, cost_init_scale and dyn_steps are validated by the typed schema, naming the key.
TEST(DiffTopConfig, NewKeysRejectBadValues) {
  auto error = [](const std::string& yaml) {
    return testing::ErrorOf<ConfigError>([&] { LoadYamlString<DiffTopConfig>(yaml, "x.yaml", "difftop"); });
  };
  EXPECT_THAT(error("model: {magnitude_reference: base}\n"), HasSubstr("magnitude_reference"));
  EXPECT_THAT(error("model: {cost_init_scale: 0}\n"), HasSubstr("cost_init_scale"));
  EXPECT_THAT(error("dyn_steps: -1\n"), HasSubstr("dyn_steps"));
  EXPECT_THAT(error("threads: -1\n"), HasSubstr("threads"));
  EXPECT_EQ(LoadYamlString<DiffTopConfig>("threads: 3\n", "x.yaml", "difftop").threads, 3);
  EXPECT_EQ(DiffTopConfig{}.threads, 0);  // the process's compute threads
}

// The ablation configs hold only `init`; they rely on the struct's defaults being the shipped default's.
TEST(DiffTopConfig, StructDefaultsAreTheShippedDefaults) {
  const DiffTopConfig shipped = LoadYamlFile<DiffTopConfig>(DiffTopConfigPath("difftop"), "difftop");
  EXPECT_EQ(ToYaml(DiffTopConfig{}), ToYaml(shipped));
  for (const DiffTopInit init : {DiffTopInit::kZero, DiffTopInit::kGaussian}) {
    DiffTopConfig expected = shipped;
    expected.init = init;
    expected.model.magnitude_reference = MagnitudeReference::kZero;
    EXPECT_EQ(ToYaml(LoadYamlFile<DiffTopConfig>(DiffTopConfigPath(std::string("difftop_") + EnumName(init) + "_init"), "difftop")),
              ToYaml(expected));
  }
}

TEST(DiffTopConfig, ShippedConfigsLoad) {
  const DiffTopConfig d = LoadYamlFile<DiffTopConfig>(DiffTopConfigPath("difftop"), "difftop");
  EXPECT_EQ(d.model.form, CostForm::kVector);
  EXPECT_EQ(d.backward.mode, BackwardMode::kImplicitGn);
  const DiffTopConfig f = LoadYamlFile<DiffTopConfig>(DiffTopConfigPath("difftop_faithful"), "difftop");
  EXPECT_EQ(f.model.form, CostForm::kScalarChunk);
  EXPECT_EQ(f.solver.max_iterations, 100);
  EXPECT_DOUBLE_EQ(f.solver.step_size, 3e-5);
  EXPECT_DOUBLE_EQ(f.solver.damping, 0.01);
  EXPECT_EQ(f.backward.mode, BackwardMode::kTruncated);
  EXPECT_EQ(f.backward.truncated_steps, 5);
  EXPECT_DOUBLE_EQ(f.w_bc, 3000.0);
  EXPECT_DOUBLE_EQ(f.w_kl, 10.0);
  EXPECT_EQ(f.model.cvae_dim, 64);
}

}  // namespace
}  // namespace difftop
