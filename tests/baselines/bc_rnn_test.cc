// BC-RNN: training windows align observation i with action i; the loss gradient matches finite
// differences (MSE and GMM); it overfits a tiny dataset; acting steps the GRU and resets it every seq_len
// steps, matching the batched forward pass on the same windows; save / load reproduces actions in every
// mode; GMM sampling is a pure function of the Reset seed; training is deterministic; it serves as a base
// policy; errors name the problem.
#include "baselines/bc_rnn.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>

#include "learning/base_policy.h"
#include "core/errors.h"
#include "core/json_io.h"
#include "core/paths.h"
#include "tests/baselines/baselines_testing.h"
#include "tests/baselines/loss_gradient_testing.h"

namespace difftop {
namespace {

using testing::ErrorOf;
using testing::LoadAs;
using testing::LoadBase;
using testing::TrainAs;
using ::testing::HasSubstr;
using testing::ToyDemoOptions;
using testing::WriteToyDemos;

BcRnnConfig SmallConfig() {
  BcRnnConfig c;
  c.encoder.latent_dim = 16;
  c.encoder.state.hidden_dims = {64};
  c.encoder.image.image_size = 16;
  c.encoder.image.channels = 8;
  c.encoder.image.kernels = {3, 3};
  c.encoder.image.strides = {2, 1};
  c.encoder.image.random_shift_pad = 1;
  c.encoder.pointnet.point_dims = {16, 32};
  c.rnn.hidden_dim = 32;
  c.rnn.num_layers = 2;
  c.head.hidden_dims = {64};
  c.seq_len = 4;
  c.train.steps = 200;
  c.train.batch_size = 8;
  c.train.optimizer.lr = 3e-3;
  c.train.log_every = 50;
  c.train.val_every = 0;
  c.train.val_fraction = 0.0;
  return c;
}

std::unique_ptr<BcRnnPolicy> MakePolicy(const BcRnnConfig& c, const std::string& mode,
                                        const DemoDataset& data) {
  return std::make_unique<BcRnnPolicy>(c, MakePolicyMetadata("bc_rnn", "", mode, data, "toy_task", "name: toy_task\n"));
}

// The observation sequence of demo episode e, as the environment would give it.
std::vector<Observation> EpisodeObservations(const std::string& path, int e) {
  const DemoEpisode ep = ReadDemoEpisode(path, e);
  std::vector<Observation> out;
  for (int64_t t = 0; t < ep.num_samples(); ++t) {
    Observation o;
    o.proprio = Eigen::Map<const Eigen::VectorXf>(ep.obs.at("agent_pos").f32.data() + t * 6, 6);
    o.state = Eigen::Map<const Eigen::VectorXf>(ep.obs.at("object").f32.data() + t * 4, 4);
    if (ep.obs.count("rgb_front")) {
      const ObsArray& a = ep.obs.at("rgb_front");
      CameraImage img;
      img.name = "front";
      img.intrinsics.height = static_cast<int>(a.step_shape[0]);
      img.intrinsics.width = static_cast<int>(a.step_shape[1]);
      img.rgb.assign(a.u8.begin() + t * a.step_size(), a.u8.begin() + (t + 1) * a.step_size());
      o.images.push_back(img);
    }
    if (ep.obs.count("points")) {
      const ObsArray& a = ep.obs.at("points");
      o.points = Eigen::Map<const Eigen::MatrixXf>(a.f32.data() + t * a.step_size(), 3, a.step_shape[0]);
    }
    out.push_back(o);
  }
  return out;
}

class BcRnnTest : public testing::ScratchDirTest {};

TEST_F(BcRnnTest, TrainingWindowsAlignObservationAndActionOfEachStep) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.steps = 6, .rgb = true, .points = true});
  const BcRnnConfig c = SmallConfig();  // seq_len 4
  for (const std::string mode : {"state", "rgb", "pointcloud"}) {
    const DemoDataset data(path, BcRnnPolicy::DatasetOptions(c, mode));
    const std::vector<SampleIndex> samples = {{0, 0}, {1, 2}, {2, 5}};
    DemoBatch batch;
    data.FillBatch(samples, &batch, /*with_next_obs=*/true);
    ObsBatch frames;
    FillSequenceFrames(batch, data.dims(), c.seq_len, &frames);
    ASSERT_EQ(frames.batch_size, 12);
    for (int b = 0; b < 3; ++b) {
      const DemoEpisode ep = ReadDemoEpisode(path, samples[b].episode);
      for (int i = 0; i < c.seq_len; ++i) {
        const int t = std::min(samples[b].t + i, 5);  // clamped to the last step
        const Eigen::Map<const Eigen::VectorXf> p(ep.obs.at("agent_pos").f32.data() + t * 6, 6);
        EXPECT_EQ(Eigen::VectorXf(frames.proprio.col(b * 4 + i)), p)
            << mode << " sample " << b << " step " << i;
        if (mode == "state") {
          const Eigen::Map<const Eigen::VectorXf> s(ep.obs.at("object").f32.data() + t * 4, 4);
          EXPECT_EQ(Eigen::VectorXf(frames.state.col(b * 4 + i)), s);
        }
        if (mode == "rgb") {
          const ObsArray& a = ep.obs.at("rgb_front");
          EXPECT_TRUE(std::equal(a.u8.begin() + t * a.step_size(), a.u8.begin() + (t + 1) * a.step_size(),
                                 frames.rgb[0].begin() + (b * 4 + i) * a.step_size()));
        }
        if (mode == "pointcloud") {
          const ObsArray& a = ep.obs.at("points");
          const Eigen::Map<const Eigen::MatrixXf> pts(a.f32.data() + t * a.step_size(), 3, 24);
          EXPECT_EQ(Eigen::MatrixXf(frames.points.middleCols((b * 4 + i) * 24, 24)), pts);
        }
        // The action of step i is a_t: the one taken after observation i.
        const Eigen::Map<const Eigen::VectorXf> a(ep.actions.data() + t * 3, 3);
        EXPECT_EQ(Eigen::VectorXf(batch.actions.block(i * 3, b, 3, 1)), a);
      }
    }
  }
  DemoBatch plain;
  const DemoDataset data(path, BcRnnPolicy::DatasetOptions(c, "state"));
  data.FillBatch(data.train_samples(), &plain);
  ObsBatch frames;
  EXPECT_THAT(ErrorOf<std::invalid_argument>([&] { FillSequenceFrames(plain, data.dims(), 4, &frames); }),
              HasSubstr("filled with next observations"));
}

TEST_F(BcRnnTest, LossGradientMatchesFiniteDifferences) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.rgb = false, .points = true});
  for (const bool gmm : {false, true}) {
    for (const std::string mode : {"state", "pointcloud"}) {
      BcRnnConfig c = SmallConfig();
      c.gmm.enabled = gmm;
      c.gmm.modes = 3;
      c.gmm.min_std = 0.05;
      const DemoDataset data(path, BcRnnPolicy::DatasetOptions(c, mode));
      auto policy = MakePolicy(c, mode, data);
      policy->set_normalizers(data.FitObsNormalizers(nn::Normalizer::Kind::kMeanStd));
      DemoBatch batch;
      data.FillBatch(std::span(data.train_samples()).subspan(0, 6), &batch, true);
      SCOPED_TRACE(mode + (gmm ? " gmm" : " mse"));
      testing::ExpectLossGradientMatches(policy.get(), batch, 7);
    }
  }
}

TEST_F(BcRnnTest, OverfitsATinyDataset) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.rgb = false, .points = false});
  for (const bool gmm : {false, true}) {
    BcRnnConfig c = SmallConfig();
    c.gmm.enabled = gmm;
    c.train.steps = 300;
    c.train.optimizer.schedule.kind = nn::LrScheduleKind::kCosine;
    c.train.optimizer.schedule.total_steps = c.train.steps;
    const DemoDataset data(path, BcRnnPolicy::DatasetOptions(c, "state"));
    auto policy = MakePolicy(c, "state", data);
    policy->set_normalizers(data.FitObsNormalizers(nn::Normalizer::Kind::kMeanStd));
    const double before = EvaluateLoss(data, data.train_samples(), 64, policy.get());
    TrainOptions run;
    run.progress = false;
    policy->Train(data, run);
    const double after = EvaluateLoss(data, data.train_samples(), 64, policy.get());
    if (gmm) {
      // A density: the negative log-likelihood falls from about na * 0.9 (wide components) to well below
      // zero (sharp components on the memorized actions).
      EXPECT_GT(before, 0.0);
      EXPECT_LT(after, -4.0) << "gmm: loss " << before << " -> " << after;
    } else {
      EXPECT_LT(after, before / 100) << "mse: loss " << before << " -> " << after;
    }
    // Acting reproduces the demonstrations of a training episode.
    const std::vector<Observation> obs = EpisodeObservations(path, 1);
    const DemoEpisode ep = ReadDemoEpisode(path, 1);
    policy->Reset(0);
    double worst = 0.0;
    for (std::size_t t = 0; t < obs.size(); ++t) {
      const Eigen::Map<const Eigen::VectorXf> a(ep.actions.data() + t * 3, 3);
      worst = std::max(worst, static_cast<double>((policy->Act(obs[t]) - a).cwiseAbs().maxCoeff()));
    }
    EXPECT_LT(worst, 0.1) << (gmm ? "gmm" : "mse");
  }
}

TEST_F(BcRnnTest, ActStepsTheGruAndResetsItEverySeqLenSteps) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.steps = 10, .rgb = false, .points = false});
  BcRnnConfig c = SmallConfig();  // seq_len 4: resets at steps 0, 4, 8
  c.train.steps = 30;
  const DemoDataset data(path, BcRnnPolicy::DatasetOptions(c, "state"));
  auto policy = MakePolicy(c, "state", data);
  TrainOptions run;
  run.progress = false;
  policy->Train(data, run);
  const std::vector<Observation> obs = EpisodeObservations(path, 2);
  // The windows starting at 0, 4 and 8 (the last one padded with o_9), through the batched forward pass.
  ObsBatch frames;
  frames.Resize(data.dims(), 12, 1);
  for (int w = 0; w < 12; ++w) SetObsFrame(obs[std::min(w, 9)], data.dims(), w, 0, &frames);
  const Eigen::MatrixXf batched = policy->PredictSequences(frames);
  policy->Reset(3);
  for (int j = 0; j < 10; ++j) {
    const Eigen::VectorXf a = policy->Act(obs[j]);
    const Eigen::VectorXf expected = batched.col(j).cwiseMax(-1.0f).cwiseMin(1.0f);
    EXPECT_LT((a - expected).cwiseAbs().maxCoeff(), 1e-5f) << "step " << j;
    EXPECT_EQ(policy->steps_since_reset(), j + 1);
  }
  // The reset matters: without it, step 4 would see o_0 .. o_4 (a policy with seq_len 8 and the same
  // weights: the parameters do not depend on seq_len).
  c.seq_len = 8;
  BcRnnPolicy longer(c, policy->metadata());
  longer.SetParameters(policy->GetParameters());
  longer.set_normalizers(policy->normalizers());
  ObsBatch eight;
  eight.Resize(data.dims(), 8, 1);
  for (int w = 0; w < 8; ++w) SetObsFrame(obs[w], data.dims(), w, 0, &eight);
  EXPECT_GT((longer.PredictSequences(eight).col(4) - batched.col(4)).cwiseAbs().maxCoeff(), 1e-4f);
  // Reset starts a new episode from a zero state: the first action repeats.
  policy->Reset(4);
  EXPECT_LT((policy->Act(obs[0]) - batched.col(0).cwiseMax(-1.0f).cwiseMin(1.0f)).cwiseAbs().maxCoeff(),
            1e-5f);
}

TEST_F(BcRnnTest, SaveLoadGivesIdenticalActionsInEveryMode) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path);
  for (const std::string mode : {"state", "rgb", "pointcloud"}) {
    BcRnnConfig c = SmallConfig();
    c.train.steps = 10;
    const DemoDataset data(path, BcRnnPolicy::DatasetOptions(c, mode));
    auto policy = MakePolicy(c, mode, data);
    TrainOptions run;
    run.progress = false;
    policy->Train(data, run);
    const std::string dir = Path("ckpt_" + mode);
    policy->Save(dir);
    const std::unique_ptr<BcRnnPolicy> loaded = LoadAs<BcRnnPolicy>(dir);
    EXPECT_EQ(loaded->kind(), "bc_rnn");
    EXPECT_EQ(loaded->observation_mode(), mode);
    EXPECT_EQ(loaded->GetParameters(), policy->GetParameters());
    const std::vector<Observation> obs = EpisodeObservations(path, 1);
    policy->Reset(7);
    loaded->Reset(7);
    for (const Observation& o : obs) {
      const Eigen::VectorXf a = policy->Act(o), b = loaded->Act(o);
      ASSERT_EQ(a.size(), 3);
      EXPECT_EQ(a, b) << mode;
      EXPECT_LE(a.cwiseAbs().maxCoeff(), 1.0f);
    }
  }
}

TEST_F(BcRnnTest, GmmSamplingIsAPureFunctionOfTheResetSeed) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.steps = 8, .rgb = false, .points = false});
  BcRnnConfig c = SmallConfig();
  c.gmm.enabled = true;
  c.gmm.test_action = GmmTestAction::kSample;
  c.gmm.min_std = 0.05;
  c.train.steps = 5;
  const DemoDataset data(path, BcRnnPolicy::DatasetOptions(c, "state"));
  auto policy = MakePolicy(c, "state", data);
  TrainOptions run;
  run.progress = false;
  policy->Train(data, run);
  policy->Save(Path("gmm"));
  const std::unique_ptr<BcRnnPolicy> loaded = LoadAs<BcRnnPolicy>(Path("gmm"));
  const std::vector<Observation> obs = EpisodeObservations(path, 0);
  auto episode = [&](BcRnnPolicy* p, uint64_t seed) {
    p->Reset(seed);
    std::vector<Eigen::VectorXf> actions;
    for (const Observation& o : obs) actions.push_back(p->Act(o));
    return actions;
  };
  EXPECT_EQ(episode(policy.get(), 11), episode(policy.get(), 11));
  EXPECT_EQ(episode(policy.get(), 11), episode(loaded.get(), 11));
  EXPECT_NE(episode(policy.get(), 11), episode(policy.get(), 12));
  // The default test action is deterministic: the most likely component's mean.
  c.gmm.test_action = GmmTestAction::kMode;
  BcRnnPolicy modal(c, policy->metadata());
  modal.SetParameters(policy->GetParameters());
  EXPECT_EQ(episode(&modal, 11), episode(&modal, 12));
}

TEST_F(BcRnnTest, TrainingIsDeterministicForASeed) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.points = false});
  auto train = [&](uint64_t seed, const std::string& dir) {
    BcRnnConfig c = SmallConfig();
    c.train.steps = 20;
    c.train.seed = seed;
    c.train.val_fraction = 0.25;
    c.train.val_every = 10;
    c.train.log_every = 10;
    const DemoDataset data(path, BcRnnPolicy::DatasetOptions(c, "rgb"));
    auto policy = MakePolicy(c, "rgb", data);
    TrainOptions run;
    run.progress = false;
    run.out_dir = dir;
    policy->Train(data, run);
    return std::make_pair(policy->GetParameters(), ReadFile(dir + "/train_log.jsonl"));
  };
  const auto a = train(3, Path("a")), b = train(3, Path("b")), c = train(4, Path("c"));
  EXPECT_EQ(a.first, b.first);
  EXPECT_EQ(a.second, b.second);
  EXPECT_NE(a.first, c.first);
}

TEST_F(BcRnnTest, TrainsFromARequestAndServesAsABasePolicy) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.episodes = 5, .rgb = false, .points = false});
  TrainRequest request;
  request.obs_mode = "state";
  request.demos_path = path;
  request.out_dir = Path("run");
  request.task_name = "toy_task";
  request.task_config_yaml = "name: toy_task\n";
  request.steps = 20;
  request.progress = false;
  request.config_path = Path("bc_rnn.yaml");
  {
    BcRnnConfig c = SmallConfig();
    c.train.val_fraction = 0.2;
    c.train.val_every = 10;
    c.train.log_every = 10;
    std::ofstream(request.config_path) << ToYaml(c);
  }
  TrainSummary summary;
  const std::unique_ptr<BcRnnPolicy> policy = TrainAs<BcRnnPolicy>(request, &summary);
  EXPECT_EQ(summary.steps, 20);
  EXPECT_TRUE(std::isfinite(summary.final_val_loss));
  const YAML::Node run = YAML::LoadFile(request.out_dir + "/config.yaml");
  EXPECT_EQ(run["policy"].as<std::string>(), "bc_rnn");
  EXPECT_EQ(ReadJsonLines(request.out_dir + "/train_log.jsonl").size(), 2u);
  const CheckpointReader r(CheckpointPath(request.out_dir));
  EXPECT_THAT(r.ListNetworks(), ::testing::UnorderedElementsAre("encoder", "rnn", "head"));
  EXPECT_EQ(ReadPolicyMetadata(r).policy_kind, "bc_rnn");
  // As a frozen base: each PredictChunkFrom is the next step, a 1-action chunk equal to Act's.
  std::unique_ptr<ChunkedPolicy> base = LoadBase(request.out_dir).policy;
  ASSERT_EQ(base->kind(), "bc_rnn");
  EXPECT_EQ(base->horizon(), 1);
  EXPECT_EQ(base->n_obs(), 1);
  const std::vector<Observation> obs = EpisodeObservations(path, 0);
  base->Reset(1);
  policy->Reset(1);
  for (const Observation& o : obs) {
    const Eigen::MatrixXf chunk = base->PredictChunkFrom({o});
    ASSERT_EQ(chunk.cols(), 1);
    EXPECT_EQ(Eigen::VectorXf(chunk.col(0).cwiseMax(-1.0f).cwiseMin(1.0f)), policy->Act(o));
  }
}

// A dependent's cache of base chunks (Residual, DiffTOP) walks each episode from Reset(seed) in order, so a
// recurrent base gives exactly the actions it would take in that episode at test time.
TEST_F(BcRnnTest, BaseChunkCacheRollsTheRecurrentBaseAlongEachEpisode) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.episodes = 3, .steps = 9, .rgb = false, .points = false});
  const BcRnnConfig c = SmallConfig();  // seq_len 4: hidden state resets at steps 0, 4, 8
  const DemoDataset data(path, BcRnnPolicy::DatasetOptions(c, "state"));
  std::unique_ptr<BcRnnPolicy> policy = MakePolicy(c, "state", data);
  BaseChunkCache cache;
  cache.Fill(policy.get(), data);
  for (int e = 0; e < data.num_episodes(); ++e) {
    const std::vector<Observation> obs = EpisodeObservations(path, e);
    policy->Reset(data.episode_seed(e));
    for (int t = 0; t < data.episode_length(e); ++t) {
      EXPECT_EQ(Eigen::VectorXf(cache.chunk({e, t})), policy->Act(obs[t])) << "episode " << e << ", step " << t;
    }
  }
  EXPECT_THROW(cache.chunk({0, data.episode_length(0)}), std::out_of_range);
}

TEST_F(BcRnnTest, ErrorsNameTheProblem) {
  const std::string path = Path("toy.h5");
  WriteToyDemos(path, ToyDemoOptions{.rgb = false});
  TrainRequest request;
  request.obs_mode = "state";
  request.demos_path = path;
  request.task_name = "toy_task";
  request.steps = 1;
  request.progress = false;
  request.config_path = Path("bc_rnn.yaml");
  std::ofstream(request.config_path) << ToYaml(SmallConfig());
  request.base_dir = Path("somewhere");
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<BcRnnPolicy>(request); }),
              HasSubstr("--base: bc_rnn trains from demonstrations alone"));
  request.base_dir.clear();
  std::ofstream(request.config_path) << "rnn: {hidden: 3}\n";
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<BcRnnPolicy>(request); }),
              HasSubstr("unknown key 'hidden' in bc_rnn.rnn"));
  std::ofstream(request.config_path) << "gmm: {enabled: true, test_action: median}\n";
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<BcRnnPolicy>(request); }), HasSubstr("test_action"));
  std::ofstream(request.config_path) << "seq_len: 0\n";
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<BcRnnPolicy>(request); }), HasSubstr("seq_len"));
  // A dataset windowed for BC does not fit.
  const BcRnnConfig c = SmallConfig();
  DemoDatasetOptions o = BcRnnPolicy::DatasetOptions(c, "state");
  o.n_obs = 4;
  const DemoDataset misaligned(path, o);
  auto policy = MakePolicy(c, "state", misaligned);
  TrainOptions run;
  run.progress = false;
  EXPECT_THAT(ErrorOf<std::invalid_argument>([&] { policy->Train(misaligned, run); }),
              HasSubstr("build it with the policy's DatasetOptions"));
  EXPECT_THAT(ErrorOf<DataError>([&] { LoadAs<BcRnnPolicy>(Path("nowhere")); }), HasSubstr("checkpoint.h5"));
}

TEST(BcRnnConfig, ShippedDefaultLoads) {
  const BcRnnConfig c = LoadYamlFile<BcRnnConfig>(Policies().DefaultConfigPath("bc_rnn"), "bc_rnn");
  EXPECT_EQ(c.seq_len, 10);
  EXPECT_FALSE(c.gmm.enabled);
  EXPECT_EQ(c.gmm.modes, 5);
  EXPECT_EQ(c.train.optimizer.schedule.total_steps, c.train.steps);
}

}  // namespace
}  // namespace difftop
