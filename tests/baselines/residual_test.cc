// Residual policy: untrained it acts bit-identically to its base (bc with chunks, bc_rnn stepping); the
// cached base chunks are what the base does along each demonstration; the loss gradient matches finite
// differences; it improves on a weak base on a tiny dataset; training copies the base so the checkpoint
// directory stands alone; save / load reproduces actions; errors name the problem.
#include "baselines/residual.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "learning/base_policy.h"
#include "baselines/bc.h"
#include "baselines/bc_rnn.h"
#include "core/errors.h"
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

ResidualConfig SmallConfig() {
  ResidualConfig c;
  c.encoder.latent_dim = 16;
  c.encoder.state.hidden_dims = {64};
  c.head.hidden_dims = {64, 64};
  c.scale = 0.5;
  c.train.steps = 300;
  c.train.batch_size = 16;
  c.train.optimizer.lr = 1e-3;
  c.train.log_every = 50;
  c.train.val_every = 0;
  c.train.val_fraction = 0.0;
  return c;
}

BcConfig SmallBc(int steps) {
  BcConfig c;
  c.encoder.latent_dim = 16;
  c.encoder.state.hidden_dims = {32};
  c.head.hidden_dims = {32};
  c.n_obs = 2;
  c.horizon = 4;
  c.n_action_steps = 2;
  c.train.steps = steps;
  c.train.batch_size = 16;
  c.train.val_fraction = 0.0;
  c.train.val_every = 0;
  return c;
}

BcRnnConfig SmallBcRnn(int steps) {
  BcRnnConfig c;
  c.encoder.latent_dim = 16;
  c.encoder.state.hidden_dims = {32};
  c.rnn.hidden_dim = 16;
  c.rnn.num_layers = 1;
  c.seq_len = 3;
  c.train.steps = steps;
  c.train.batch_size = 8;
  c.train.val_fraction = 0.0;
  c.train.val_every = 0;
  return c;
}

// The observation sequence of demo episode e (state mode), as the environment would give it.
std::vector<Observation> EpisodeObservations(const std::string& path, int e) {
  const DemoEpisode ep = ReadDemoEpisode(path, e);
  std::vector<Observation> out;
  for (int64_t t = 0; t < ep.num_samples(); ++t) {
    Observation o;
    o.proprio = Eigen::Map<const Eigen::VectorXf>(ep.obs.at("agent_pos").f32.data() + t * 6, 6);
    o.state = Eigen::Map<const Eigen::VectorXf>(ep.obs.at("object").f32.data() + t * 4, 4);
    out.push_back(o);
  }
  return out;
}

class ResidualTest : public testing::ScratchDirTest {
 protected:
  // Trains a base on the toy demos into Path(name) (state mode) and returns its directory.
  std::string TrainBase(const std::string& kind, int steps, const std::string& name) {
    TrainRequest r;
    r.obs_mode = "state";
    r.demos_path = Path("toy.h5");
    r.out_dir = Path(name);
    r.task_name = "toy_task";
    r.task_config_yaml = "name: toy_task\n";
    r.progress = false;
    r.config_path = Path(name + ".yaml");
    std::ofstream(r.config_path) << (kind == "bc" ? ToYaml(SmallBc(steps)) : ToYaml(SmallBcRnn(steps)));
    if (kind == "bc") {
      TrainAs<BcPolicy>(r);
    } else {
      TrainAs<BcRnnPolicy>(r);
    }
    return r.out_dir;
  }
  TrainRequest ResidualRequest(const std::string& base_dir, const std::string& out, int steps) {
    TrainRequest r;
    r.obs_mode = "state";
    r.demos_path = Path("toy.h5");
    r.out_dir = out;
    r.task_name = "toy_task";
    r.task_config_yaml = "name: toy_task\n";
    r.steps = steps;
    r.progress = false;
    r.base_dir = base_dir;
    r.config_path = Path("residual.yaml");
    std::ofstream(r.config_path) << ToYaml(SmallConfig());
    return r;
  }
};

TEST_F(ResidualTest, UntrainedActsBitIdenticallyToItsBase) {
  WriteToyDemos(Path("toy.h5"), ToyDemoOptions{.steps = 9, .rgb = false, .points = false});
  for (const std::string kind : {"bc", "bc_rnn"}) {
    const std::string base_dir = TrainBase(kind, 30, "base_" + kind);
    const DemoDataset data(Path("toy.h5"), BcPolicy::DatasetOptions(SmallBc(1), "state"));
    PolicyMetadata m = MakePolicyMetadata("residual", "", "state", data, "toy_task", "name: toy_task\n");
    ResidualPolicy residual(SmallConfig(), m, LoadBase(base_dir));
    const std::unique_ptr<ChunkedPolicy> base = LoadBase(base_dir).policy;
    EXPECT_EQ(residual.horizon(), kind == "bc" ? 4 : 1);
    EXPECT_EQ(residual.n_action_steps(), kind == "bc" ? 2 : 1);
    for (int e : {0, 3}) {
      const std::vector<Observation> obs = EpisodeObservations(Path("toy.h5"), e);
      residual.Reset(5);
      base->Reset(5);
      for (const Observation& o : obs) {
        const Eigen::VectorXf a = residual.Act(o), b = base->Act(o);
        EXPECT_EQ(a, b) << kind;
      }
    }
  }
}

TEST_F(ResidualTest, CachesWhatTheBaseDoesAlongEachDemonstration) {
  WriteToyDemos(Path("toy.h5"), ToyDemoOptions{.steps = 7, .rgb = false, .points = false});
  for (const std::string kind : {"bc", "bc_rnn"}) {
    const std::string base_dir = TrainBase(kind, 20, "base_" + kind);
    std::unique_ptr<ChunkedPolicy> probe = LoadBase(base_dir).policy;
    const DemoDataset data(Path("toy.h5"), ResidualPolicy::DatasetOptions(SmallConfig(), "state", probe.get()));
    ResidualPolicy residual(
        SmallConfig(), MakePolicyMetadata("residual", "", "state", data, "toy_task", "name: toy_task\n"),
        LoadBase(base_dir));
    residual.CacheBaseChunks(data);
    for (int e = 0; e < data.num_episodes(); ++e) {
      const std::vector<Observation> obs = EpisodeObservations(Path("toy.h5"), e);
      std::deque<Observation> history;
      probe->Reset(data.episode_seed(e));
      for (int t = 0; t < data.episode_length(e); ++t) {
        history.push_back(obs[t]);
        // bc: the chunk of the window ending at t; bc_rnn: its step t since Reset (one query per step).
        const Eigen::MatrixXf chunk = probe->PredictChunkFrom(history).cwiseMax(-1.0f).cwiseMin(1.0f);
        EXPECT_EQ(Eigen::VectorXf(residual.cached_base_chunk({e, t})),
                  Eigen::Map<const Eigen::VectorXf>(chunk.data(), chunk.size()))
            << kind << " episode " << e << " step " << t;
      }
    }
  }
  EXPECT_THROW(ResidualPolicy(SmallConfig(), PolicyMetadata{}, BasePolicy{}), std::invalid_argument);
}

TEST_F(ResidualTest, LossGradientMatchesFiniteDifferences) {
  WriteToyDemos(Path("toy.h5"), ToyDemoOptions{.rgb = false, .points = false});
  const std::string base_dir = TrainBase("bc", 10, "base");
  std::unique_ptr<ChunkedPolicy> base = LoadBase(base_dir).policy;
  const DemoDataset data(Path("toy.h5"), ResidualPolicy::DatasetOptions(SmallConfig(), "state", base.get()));
  ResidualPolicy residual(
      SmallConfig(), MakePolicyMetadata("residual", "", "state", data, "toy_task", "name: toy_task\n"),
      BasePolicy{std::move(base), base_dir});
  residual.CacheBaseChunks(data);
  residual.set_normalizers(data.FitObsNormalizers(nn::Normalizer::Kind::kMeanStd));
  // Move the zero last layer off zero so that every layer has a gradient.
  Rng rng(4);
  nn::Vector<float> theta = residual.GetParameters();
  for (Eigen::Index i = 0; i < theta.size(); ++i) theta[i] += static_cast<float>(0.05 * rng.Uniform(-1, 1));
  residual.SetParameters(theta);
  DemoBatch batch;
  data.FillBatch(std::span(data.train_samples()).subspan(0, 8), &batch);
  testing::ExpectLossGradientMatches(&residual, batch, 5);
}

TEST_F(ResidualTest, CorrectsAWeakBaseOnATinyDataset) {
  WriteToyDemos(Path("toy.h5"), ToyDemoOptions{.rgb = false, .points = false});
  for (const std::string kind : {"bc", "bc_rnn"}) {
    // Bases far from fitting (bc_rnn learns the toy data faster: fewer steps).
    const std::string base_dir = TrainBase(kind, kind == "bc" ? 40 : 6, "weak_" + kind);
    ResidualConfig c = SmallConfig();
    c.scale = 1.0;
    c.train.optimizer.schedule = {nn::LrScheduleKind::kCosine, 0, c.train.steps, 0.0};
    std::unique_ptr<ChunkedPolicy> base = LoadBase(base_dir).policy;
    const DemoDataset data(Path("toy.h5"), ResidualPolicy::DatasetOptions(c, "state", base.get()));
    ResidualPolicy residual(c, MakePolicyMetadata("residual", "", "state", data, "toy_task", "name: toy_task\n"),
                            BasePolicy{std::move(base), base_dir});
    residual.CacheBaseChunks(data);
    const double before = EvaluateLoss(data, data.train_samples(), 64, &residual);  // the base's own error
    TrainOptions run;
    run.progress = false;
    residual.Train(data, run);
    const double after = EvaluateLoss(data, data.train_samples(), 64, &residual);
    EXPECT_GT(before, 0.01) << kind;
    EXPECT_LT(after, before / 20) << kind << ": loss " << before << " -> " << after;
  }
}

TEST_F(ResidualTest, TrainingCopiesTheBaseAndTheCheckpointStandsAlone) {
  WriteToyDemos(Path("toy.h5"), ToyDemoOptions{.rgb = false, .points = false});
  for (const std::string kind : {"bc", "bc_rnn"}) {
    const std::string base_dir = TrainBase(kind, 10, "base_" + kind);
    const std::string out = Path("residual_" + kind);
    TrainSummary summary;
    const std::unique_ptr<ResidualPolicy> trained =
        TrainAs<ResidualPolicy>(ResidualRequest(base_dir, out, 20), &summary);
    EXPECT_EQ(summary.steps, 20);
    EXPECT_TRUE(FileExists(out + "/base/checkpoint.h5"));
    EXPECT_TRUE(FileExists(out + "/base/train_log.jsonl"));  // the whole directory
    const CheckpointReader r(CheckpointPath(out));
    EXPECT_EQ(r.GetMetadata("base_kind"), kind);
    EXPECT_THAT(r.ListNetworks(), ::testing::UnorderedElementsAre("encoder", "head"));
    std::filesystem::remove_all(base_dir);
    const std::unique_ptr<ResidualPolicy> loaded = LoadAs<ResidualPolicy>(out);
    ASSERT_EQ(loaded->kind(), "residual");
    const std::vector<Observation> obs = EpisodeObservations(Path("toy.h5"), 2);
    trained->Reset(9);
    loaded->Reset(9);
    for (const Observation& o : obs) EXPECT_EQ(trained->Act(o), loaded->Act(o)) << kind;
    // Saving elsewhere copies the base along.
    trained->Save(Path("copy_" + kind));
    const std::unique_ptr<ResidualPolicy> copy = LoadAs<ResidualPolicy>(Path("copy_" + kind));
    trained->Reset(2);
    copy->Reset(2);
    for (const Observation& o : obs) EXPECT_EQ(trained->Act(o), copy->Act(o)) << kind;
  }
}

TEST_F(ResidualTest, TrainSeedsIncludeTheBasesSeeds) {
  WriteToyDemos(Path("toy.h5"), ToyDemoOptions{.episodes = 3, .rgb = false, .points = false});
  const DemoDataset data(Path("toy.h5"), BcPolicy::DatasetOptions(SmallBc(1), "state"));
  PolicyMetadata base_meta = MakePolicyMetadata("bc", "", "state", data, "t", "");
  base_meta.train_seeds = {501, 900, 7};
  const BasePolicy base{std::make_unique<BcPolicy>(SmallBc(1), base_meta), ""};
  TrainRequest request;
  request.obs_mode = "state";
  request.task_name = "t";
  const PolicyMetadata m = registry_internal::TrainingMetadata("residual", request, data, base);
  EXPECT_EQ(m.train_seeds, (std::vector<uint64_t>{500, 501, 502, 900, 7}));
}

TEST_F(ResidualTest, ErrorsNameTheProblem) {
  WriteToyDemos(Path("toy.h5"), ToyDemoOptions{.rgb = false, .points = false});
  const std::string base_dir = TrainBase("bc", 2, "base");
  TrainRequest r = ResidualRequest("", Path("out"), 1);
  EXPECT_THAT(
      ErrorOf<ConfigError>([&] { TrainAs<ResidualPolicy>(r); }),
      HasSubstr("--base: residual needs --base <checkpoint dir> of a trained base policy (bc, bc_rnn"));
  r.base_dir = Path("nowhere");
  EXPECT_THAT(ErrorOf<DataError>([&] { TrainAs<ResidualPolicy>(r); }), HasSubstr("checkpoint.h5"));
  r.base_dir = base_dir;
  r.task_name = "lift_cube";
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<ResidualPolicy>(r); }),
              HasSubstr("holds a policy for task 'toy_task', not 'lift_cube'"));
  r.task_name = "toy_task";
  r.obs_mode = "pointcloud";
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<ResidualPolicy>(r); }),
              HasSubstr("holds a policy for observation mode 'state', not 'pointcloud'"));
  r.obs_mode = "state";
  std::ofstream(r.config_path) << "scale: 0\n";
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<ResidualPolicy>(r); }), HasSubstr("scale"));
  std::ofstream(r.config_path) << "horizon: 4\n";
  EXPECT_THAT(ErrorOf<ConfigError>([&] { TrainAs<ResidualPolicy>(r); }),
              HasSubstr("unknown key 'horizon' in residual"));
  // A residual checkpoint cannot serve as a base itself.
  std::ofstream(r.config_path) << ToYaml(SmallConfig());
  TrainAs<ResidualPolicy>(r);
  EXPECT_THAT(ErrorOf<DataError>([&] { LoadBase(Path("out")); }),
              HasSubstr("a 'residual' policy cannot serve as a base policy (base policies: bc, bc_rnn, diffusion)"));
  EXPECT_THAT(ErrorOf<DataError>([&] { LoadAs<ResidualPolicy>(base_dir); }),
              HasSubstr("holds a 'bc' policy, not 'residual'"));
}

TEST(ResidualConfig, ShippedDefaultLoads) {
  const ResidualConfig c = LoadYamlFile<ResidualConfig>(Policies().DefaultConfigPath("residual"), "residual");
  EXPECT_EQ(c.head.output_activation, nn::Activation::kTanh);
  EXPECT_EQ(c.scale, 0.5);
  EXPECT_EQ(c.train.optimizer.schedule.total_steps, c.train.steps);
}

}  // namespace
}  // namespace difftop
