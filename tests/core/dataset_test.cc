// DemoDataset: windows, chunks and their padding, next observations, normalizers on the train split, the
// seeded episode split, batch buffers, and the error messages. The demonstration files are written by
// hand with DemoWriter, with values that encode (episode, step, index) so every copy can be checked.
#include "core/dataset.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <limits>
#include <set>

#include "core/demo_file.h"
#include "core/errors.h"
#include "tests/core/scratch_dir_testing.h"

namespace difftop {
namespace {

using testing::ErrorOf;
using ::testing::HasSubstr;

constexpr int kNa = 2, kP = 6, kS = 4, kH = 4, kW = 5, kN = 8;

float ActionValue(int e, int t, int i) { return 0.01f * (100 * e + 10 * t + i); }
float ProprioValue(int e, int t, int i) { return 100.0f * e + t + 0.1f * i; }
float StateValue(int e, int t, int i) { return -(100.0f * e + t) - 0.01f * i; }
uint8_t PixelValue(int e, int t, int i) { return static_cast<uint8_t>((16 * e + 3 * t + i) % 251); }
float PointValue(int e, int t, int i) { return 1000.0f * e + 10.0f * t + 0.001f * i; }

DemoEpisode MakeEpisode(int e, int T, bool with_images, bool with_points) {
  DemoEpisode ep;
  ep.seed = 1000 + e;
  ep.success = true;
  ep.action_dim = kNa;
  ep.state_dim = 1;
  for (int t = 0; t < T; ++t) {
    for (int i = 0; i < kNa; ++i) ep.actions.push_back(ActionValue(e, t, i));
    ep.states.push_back(t);
    ep.rewards.push_back(0.0f);
    ep.dones.push_back(t + 1 == T);
    std::vector<float> p(kP), s(kS), pts(3 * kN);
    for (int i = 0; i < kP; ++i) p[i] = ProprioValue(e, t, i);
    for (int i = 0; i < kS; ++i) s[i] = StateValue(e, t, i);
    for (int i = 0; i < 3 * kN; ++i) pts[i] = PointValue(e, t, i);
    ep.AppendObs("agent_pos", {kP}, p.data());
    ep.AppendObs("object", {kS}, s.data());
    if (with_images) {
      std::vector<uint8_t> img(kH * kW * 3);
      for (int i = 0; i < kH * kW * 3; ++i) img[i] = PixelValue(e, t, i);
      ep.AppendObs("rgb_front", {kH, kW, 3}, img.data());
    }
    if (with_points) ep.AppendObs("points", {kN, 3}, pts.data());
  }
  return ep;
}

class DemoDatasetTest : public testing::ScratchDirTest {
 protected:
  // Episodes of lengths 3, 5, 4, 6, 2.
  std::string Write(const std::string& name, bool images = true, bool points = true,
                    std::vector<int> lengths = {3, 5, 4, 6, 2}) {
    const std::string path = Path(name);
    DemoWriter w(path, "toy_task", "name: toy_task\n");
    for (std::size_t e = 0; e < lengths.size(); ++e)
      w.Write(MakeEpisode(static_cast<int>(e), lengths[e], images, points));
    w.Finish(static_cast<int>(lengths.size()), 0);
    return path;
  }
  static DemoDatasetOptions Options(const std::string& mode, int n_obs = 3, int horizon = 4) {
    DemoDatasetOptions o;
    o.obs_mode = mode;
    o.n_obs = n_obs;
    o.horizon = horizon;
    o.val_fraction = 0.0;
    return o;
  }
};

TEST_F(DemoDatasetTest, ReadsDimsAndEverySampleOnce) {
  const DemoDataset data(Write("d.h5"), Options("state"));
  EXPECT_EQ(data.task(), "toy_task");
  EXPECT_EQ(data.num_episodes(), 5);
  EXPECT_EQ(data.action_dim(), kNa);
  EXPECT_EQ(data.dims().proprio_dim, kP);
  EXPECT_EQ(data.dims().state_dim, kS);
  EXPECT_TRUE(data.dims().cameras.empty());
  EXPECT_EQ(data.dims().point_rows, 0);
  EXPECT_EQ(data.episode_length(1), 5);
  EXPECT_EQ(data.episode_seed(3), 1003u);
  EXPECT_EQ(data.train_samples().size(), 3u + 5 + 4 + 6 + 2);
  EXPECT_TRUE(data.val_samples().empty());
  EXPECT_EQ(data.train_samples()[3], (SampleIndex{1, 0}));
  EXPECT_FLOAT_EQ(data.action(2, 3)[1], ActionValue(2, 3, 1));
}

TEST_F(DemoDatasetTest, WindowsRepeatTheFirstObservationAndChunksRepeatTheLastAction) {
  const DemoDataset data(Write("d.h5"), Options("state", /*n_obs=*/3, /*horizon=*/4));
  DemoBatch batch;
  // Episode 0 has T = 3: t = 0 (start), t = 1, t = 2 (last step); episode 1 t = 4 (T = 5, no padding).
  const std::vector<SampleIndex> samples = {{0, 0}, {0, 1}, {0, 2}, {1, 4}, {1, 2}};
  data.FillBatch(samples, &batch);
  ASSERT_EQ(batch.size(), 5);
  ASSERT_EQ(batch.obs.proprio.rows(), 3 * kP);
  ASSERT_EQ(batch.obs.state.rows(), 3 * kS);
  ASSERT_EQ(batch.actions.rows(), 4 * kNa);
  const int expected_frames[5][3] = {{0, 0, 0}, {0, 0, 1}, {0, 1, 2}, {2, 3, 4}, {0, 1, 2}};
  const int expected_actions[5][4] = {{0, 1, 2, 2}, {1, 2, 2, 2}, {2, 2, 2, 2}, {4, 4, 4, 4}, {2, 3, 4, 4}};
  const int expected_valid[5] = {3, 2, 1, 1, 3};
  for (int b = 0; b < 5; ++b) {
    const int e = samples[b].episode;
    for (int f = 0; f < 3; ++f) {
      for (int i = 0; i < kP; ++i) {
        EXPECT_FLOAT_EQ(batch.obs.proprio(f * kP + i, b), ProprioValue(e, expected_frames[b][f], i))
            << b << " " << f;
      }
      for (int i = 0; i < kS; ++i) {
        EXPECT_FLOAT_EQ(batch.obs.state(f * kS + i, b), StateValue(e, expected_frames[b][f], i));
      }
    }
    for (int k = 0; k < 4; ++k) {
      for (int i = 0; i < kNa; ++i) {
        EXPECT_FLOAT_EQ(batch.actions(k * kNa + i, b), ActionValue(e, expected_actions[b][k], i))
            << b << " " << k;
      }
    }
    EXPECT_EQ(batch.num_valid_actions[b], expected_valid[b]);
  }
  EXPECT_EQ(batch.samples, samples);
  EXPECT_EQ(batch.next_obs.batch_size, 0);
}

TEST_F(DemoDatasetTest, NextObservationsAreTheWindowsAfterEachActionClampedAtTheEnd) {
  const DemoDataset data(Write("d.h5"), Options("state", /*n_obs=*/2, /*horizon=*/3));
  DemoBatch batch;
  const std::vector<SampleIndex> samples = {{1, 1}, {0, 1}};  // T = 5 and T = 3
  data.FillBatch(samples, &batch, /*with_next_obs=*/true);
  ASSERT_EQ(batch.next_obs.batch_size, 2 * 3);
  ASSERT_EQ(batch.next_obs.n_obs, 2);
  // Window b H + k - 1 ends at min(t + k, T - 1): sample 0: 2, 3, 4; sample 1: 2, 2, 2.
  const int ends[2][3] = {{2, 3, 4}, {2, 2, 2}};
  for (int b = 0; b < 2; ++b) {
    for (int k = 1; k <= 3; ++k) {
      const int end = ends[b][k - 1];
      for (int f = 0; f < 2; ++f) {
        const int frame = std::max(0, end - 1 + f);
        EXPECT_FLOAT_EQ(batch.next_obs.proprio(f * kP + 2, b * 3 + k - 1),
                        ProprioValue(samples[b].episode, frame, 2));
      }
    }
  }
  EXPECT_EQ(batch.num_valid_next_obs[0], 3);  // min(3, 5 - 1 - 1)
  EXPECT_EQ(batch.num_valid_next_obs[1], 1);  // min(3, 3 - 1 - 1)
  // Asking again without next observations drops them.
  data.FillBatch(samples, &batch);
  EXPECT_EQ(batch.next_obs.batch_size, 0);
}

TEST_F(DemoDatasetTest, CopiesImagesAndPointsFrameByFrame) {
  const std::string path = Write("d.h5");
  const DemoDataset rgb(path, Options("rgb", 2, 2));
  ASSERT_EQ(rgb.dims().cameras.size(), 1u);
  EXPECT_EQ(rgb.dims().cameras[0].name, "front");
  EXPECT_EQ(rgb.dims().cameras[0].height, kH);
  EXPECT_EQ(rgb.dims().cameras[0].width, kW);
  EXPECT_EQ(rgb.dims().state_dim, 0);
  DemoBatch batch;
  rgb.FillBatch(std::vector<SampleIndex>{{3, 0}, {3, 5}}, &batch);
  EXPECT_EQ(batch.obs.state.size(), 0);
  ASSERT_EQ(batch.obs.rgb.size(), 1u);
  const int bytes = kH * kW * 3;
  ASSERT_EQ(batch.obs.rgb[0].size(), 4u * bytes);
  const int frames[2][2] = {{0, 0}, {4, 5}};
  for (int b = 0; b < 2; ++b) {
    for (int f = 0; f < 2; ++f) {
      for (int i : {0, 7, bytes - 1}) {
        EXPECT_EQ(batch.obs.rgb[0][(b * 2 + f) * bytes + i], PixelValue(3, frames[b][f], i));
      }
    }
  }
  const DemoDataset pc(path, Options("pointcloud", 2, 2));
  EXPECT_EQ(pc.dims().point_rows, 3);
  EXPECT_EQ(pc.dims().num_points, kN);
  pc.FillBatch(std::vector<SampleIndex>{{3, 0}, {3, 5}}, &batch);
  ASSERT_EQ(batch.obs.points.rows(), 3);
  ASSERT_EQ(batch.obs.points.cols(), 4 * kN);
  EXPECT_TRUE(batch.obs.rgb.empty());
  for (int b = 0; b < 2; ++b) {
    for (int f = 0; f < 2; ++f) {
      for (int n : {0, kN - 1}) {
        for (int r = 0; r < 3; ++r) {
          // The file stores (N, 3) point-major: value index n * 3 + r.
          EXPECT_FLOAT_EQ(batch.obs.points(r, (b * 2 + f) * kN + n), PointValue(3, frames[b][f], n * 3 + r));
        }
      }
    }
  }
}

TEST_F(DemoDatasetTest, BatchBuffersAreReusedAtTheSameSize) {
  const DemoDataset data(Write("d.h5"), Options("rgb"));
  DemoBatch batch;
  data.FillBatch(std::vector<SampleIndex>{{0, 0}, {1, 1}}, &batch);
  const float* proprio = batch.obs.proprio.data();
  const uint8_t* rgb = batch.obs.rgb[0].data();
  const float* actions = batch.actions.data();
  data.FillBatch(std::vector<SampleIndex>{{2, 3}, {4, 1}}, &batch);
  EXPECT_EQ(batch.obs.proprio.data(), proprio);
  EXPECT_EQ(batch.obs.rgb[0].data(), rgb);
  EXPECT_EQ(batch.actions.data(), actions);
}

TEST_F(DemoDatasetTest, SplitIsBySeededEpisodePermutation) {
  const std::string path = Write("d.h5", false, false, {3, 3, 3, 3, 3, 3, 3, 3, 3, 3});
  DemoDatasetOptions o = Options("state");
  o.val_fraction = 0.3;
  std::set<std::vector<int>> distinct;
  for (uint64_t seed : {0, 1, 2, 3}) {
    o.split_seed = seed;
    const DemoDataset a(path, o), b(path, o);
    EXPECT_EQ(a.val_episodes(), b.val_episodes()) << "same seed, same split";
    ASSERT_EQ(a.val_episodes().size(), 3u);
    ASSERT_EQ(a.train_episodes().size(), 7u);
    std::set<int> all(a.train_episodes().begin(), a.train_episodes().end());
    all.insert(a.val_episodes().begin(), a.val_episodes().end());
    EXPECT_EQ(all.size(), 10u) << "the splits partition the episodes";
    EXPECT_TRUE(std::is_sorted(a.val_episodes().begin(), a.val_episodes().end()));
    EXPECT_EQ(a.val_samples().size(), 9u);
    for (const SampleIndex& s : a.val_samples()) {
      EXPECT_TRUE(std::count(a.val_episodes().begin(), a.val_episodes().end(), s.episode));
    }
    distinct.insert(a.val_episodes());
  }
  EXPECT_GT(distinct.size(), 1u) << "the seed changes the split";
  // A small val_fraction still holds out one episode; the train split keeps at least one.
  o.val_fraction = 0.01;
  EXPECT_EQ(DemoDataset(path, o).val_episodes().size(), 1u);
  o.val_fraction = 0.99;
  EXPECT_EQ(DemoDataset(path, o).train_episodes().size(), 1u);
}

TEST_F(DemoDatasetTest, NormalizersAreFittedOnTheTrainSplitOnly) {
  const std::string path = Write("d.h5", false, false);
  DemoDatasetOptions o = Options("state");
  o.val_fraction = 0.4;
  o.split_seed = 5;
  const DemoDataset data(path, o);
  ASSERT_EQ(data.val_episodes().size(), 2u);
  // Expected statistics of proprio dimension 1 and state dimension 3 over the train episodes' steps.
  std::vector<double> p, s;
  for (int e : data.train_episodes()) {
    for (int t = 0; t < data.episode_length(e); ++t) {
      p.push_back(ProprioValue(e, t, 1));
      s.push_back(StateValue(e, t, 3));
    }
  }
  auto mean = [](const std::vector<double>& v) {
    double m = 0;
    for (double x : v) m += x;
    return m / v.size();
  };
  auto stddev = [&](const std::vector<double>& v) {
    const double m = mean(v);
    double q = 0;
    for (double x : v) q += (x - m) * (x - m);
    return std::sqrt(q / v.size());
  };
  const ObsNormalizers ms = data.FitObsNormalizers(nn::Normalizer::Kind::kMeanStd);
  ASSERT_EQ(ms.proprio.dim(), kP);
  ASSERT_EQ(ms.state.dim(), kS);
  EXPECT_NEAR(ms.proprio.scale()(1), 1.0 / stddev(p), 1e-9);
  EXPECT_NEAR(ms.proprio.offset()(1), -mean(p) / stddev(p), 1e-9);
  EXPECT_NEAR(ms.state.scale()(3), 1.0 / stddev(s), 1e-9);
  const ObsNormalizers mm = data.FitObsNormalizers(nn::Normalizer::Kind::kMinMax);
  const double lo = *std::min_element(p.begin(), p.end()), hi = *std::max_element(p.begin(), p.end());
  EXPECT_NEAR(mm.proprio.scale()(1), 2.0 / (hi - lo), 1e-6);
  EXPECT_EQ(data.FitObsNormalizers(nn::Normalizer::Kind::kIdentity).state.kind(),
            nn::Normalizer::Kind::kIdentity);
  // Actions are already in [-1, 1]: the identity.
  const nn::Normalizer a = data.action_normalizer();
  EXPECT_EQ(a.dim(), kNa);
  EXPECT_EQ(a.kind(), nn::Normalizer::Kind::kIdentity);
  // Applying them to a batch normalizes every frame with the same statistics.
  DemoBatch batch;
  data.FillBatch(std::vector<SampleIndex>{{data.train_episodes()[0], 2}}, &batch);
  ObsBatch normalized = batch.obs;
  ms.Apply(&normalized);
  for (int f = 0; f < 3; ++f) {
    const double x = batch.obs.proprio(f * kP + 1, 0);
    EXPECT_NEAR(normalized.proprio(f * kP + 1, 0), x * ms.proprio.scale()(1) + ms.proprio.offset()(1), 1e-4);
  }
  // Far outside the statistics, a fitted normalizer's output is clamped to +-kClip (both kinds); the
  // identity leaves values alone.
  ObsBatch far = batch.obs;
  far.proprio.row(1).setConstant(1e6f);
  far.state.row(3).setConstant(-1e30f);
  for (const ObsNormalizers& n : {ms, mm}) {
    ObsBatch out = far;
    n.Apply(&out);
    EXPECT_FLOAT_EQ(out.proprio(1, 0), static_cast<float>(ObsNormalizers::kClip));
    EXPECT_FLOAT_EQ(out.state(3, 0), static_cast<float>(-ObsNormalizers::kClip));
    EXPECT_LE(out.proprio.cwiseAbs().maxCoeff(), ObsNormalizers::kClip);
  }
  ObsBatch same = far;
  data.FitObsNormalizers(nn::Normalizer::Kind::kIdentity).Apply(&same);
  EXPECT_EQ(same.proprio(1, 0), 1e6f);
}

TEST_F(DemoDatasetTest, MaxEpisodesLoadsTheFirstOnes) {
  DemoDatasetOptions o = Options("state");
  o.max_episodes = 2;
  const DemoDataset data(Write("d.h5"), o);
  EXPECT_EQ(data.num_episodes(), 2);
  EXPECT_EQ(data.train_samples().size(), 3u + 5);
}

TEST_F(DemoDatasetTest, MissingKeysNameTheKeyAndHowToRecordIt) {
  const std::string state_only = Write("state_only.h5", /*images=*/false, /*points=*/false);
  std::string e = ErrorOf<DataError>([&] { DemoDataset(state_only, Options("rgb")); });
  EXPECT_THAT(e, HasSubstr(state_only + ": "));
  EXPECT_THAT(e, HasSubstr("needs an rgb_<camera> key"));
  EXPECT_THAT(e, HasSubstr("agent_pos, object"));
  EXPECT_THAT(e, HasSubstr("difftop demos --task toy_task --obs rgb --out " + state_only));
  e = ErrorOf<DataError>([&] { DemoDataset(state_only, Options("pointcloud")); });
  EXPECT_THAT(
      e, HasSubstr("/data/demo_0/obs/points: missing: observation mode 'pointcloud' needs key 'points'"));
  EXPECT_THAT(e, HasSubstr("difftop demos --task toy_task --obs pointcloud"));
  DemoDatasetOptions wrist = Options("rgb");
  wrist.cameras = {"wrist"};
  e = ErrorOf<DataError>([&] { DemoDataset(Write("with_images.h5"), wrist); });
  EXPECT_THAT(e, HasSubstr("obs/rgb_wrist: missing"));
  EXPECT_THAT(e, HasSubstr("rgb_front"));
}

TEST_F(DemoDatasetTest, EmptyAndMissingFilesAreDataErrors) {
  const std::string path = Path("empty.h5");
  {
    DemoWriter w(path, "toy_task", "name: toy_task\n");
    w.Finish(4, 4);
  }
  const std::string e = ErrorOf<DataError>([&] { DemoDataset(path, Options("state")); });
  EXPECT_THAT(e, HasSubstr(path + ": /data: the file holds no demonstrations (attempted 4, dropped 4)"));
  EXPECT_THAT(e, HasSubstr("difftop demos --task toy_task --obs state"));
  EXPECT_THAT(ErrorOf<DataError>([&] { DemoDataset(Path("nope.h5"), Options("state")); }),
              HasSubstr("nope.h5"));
}

TEST_F(DemoDatasetTest, RejectsBadOptionsAndSamples) {
  const std::string path = Write("d.h5", false, false);
  EXPECT_THROW(DemoDataset(path, Options("depth")), std::invalid_argument);
  EXPECT_THROW(DemoDataset(path, Options("state", 0, 4)), std::invalid_argument);
  DemoDatasetOptions o = Options("state");
  o.val_fraction = 1.0;
  EXPECT_THROW(DemoDataset(path, o), std::invalid_argument);
  const DemoDataset data(path, Options("state"));
  DemoBatch batch;
  EXPECT_THROW(data.FillBatch(std::vector<SampleIndex>{{0, 3}}, &batch), std::out_of_range);
  EXPECT_THROW(data.FillBatch(std::vector<SampleIndex>{{5, 0}}, &batch), std::out_of_range);
}

TEST(ObsBatch, SetObsFrameCopiesAnObservationAndChecksSizes) {
  ObsDims dims;
  dims.proprio_dim = 2;
  dims.state_dim = 1;
  dims.cameras = {{"front", 2, 3}};
  dims.point_rows = 3;
  dims.num_points = 2;
  ObsBatch batch;
  batch.Resize(dims, 2, 2);
  Observation obs;
  obs.proprio = Eigen::Vector2f(1, 2);
  obs.state = Eigen::VectorXf::Constant(1, 7);
  CameraImage img;
  img.name = "front";
  img.intrinsics.height = 2;
  img.intrinsics.width = 3;
  img.rgb.assign(18, 9);
  obs.images = {img};
  obs.points = Eigen::MatrixXf::Constant(3, 2, 0.5f);
  SetObsFrame(obs, dims, 1, 0, &batch);
  EXPECT_EQ(batch.proprio(1, 1), 2.0f);
  EXPECT_EQ(batch.state(0, 1), 7.0f);
  EXPECT_EQ(batch.rgb[0][2 * 18], 9);
  EXPECT_EQ(batch.points(2, 2 * 2 + 1), 0.5f);
  Observation wrong = obs;
  wrong.images[0].name = "side";
  EXPECT_THAT(ErrorOf<std::invalid_argument>([&] { SetObsFrame(wrong, dims, 0, 0, &batch); }),
              HasSubstr("no image of camera 'front' (it has: side)"));
  wrong = obs;
  wrong.points.resize(3, 5);
  EXPECT_THAT(ErrorOf<std::invalid_argument>([&] { SetObsFrame(wrong, dims, 0, 0, &batch); }),
              HasSubstr("points are 3 x 5, the policy expects 3 x 2"));
  EXPECT_THROW(SetObsFrame(obs, dims, 2, 0, &batch), std::invalid_argument);
}

}  // namespace
}  // namespace difftop

namespace difftop {
namespace {

// Issue 13 item 6: damaged demonstrations used to give internal errors ("map::at", "Normalizer: scale must
// be finite (entry 2)", "lower optimizer.lr") or pass silently (NaN in one demo only made the validation
// loss null). Every one now names the file, the dataset, the episode and the step.
class DamagedDemosTest : public DemoDatasetTest {
 protected:
  // Five episodes of length 4; `damage` edits episode 2 before it is written.
  template <class F>
  std::string WriteDamaged(const std::string& name, F damage) {
    const std::string path = Path(name);
    DemoWriter w(path, "toy_task", "name: toy_task\n");
    for (int e = 0; e < 5; ++e) {
      DemoEpisode ep = MakeEpisode(e, 4, false, false);
      if (e == 2) damage(&ep);
      w.Write(ep);
    }
    w.Finish(5, 0);
    return path;
  }
  void SetNumDemos(const std::string& path, int64_t n) {
    h5::File f = h5::File::Open(path, h5::File::Mode::kReadWrite);
    f.OpenGroup("data").SetIntAttribute("num_demos", n);
  }
};

TEST_F(DamagedDemosTest, NanInTheObservationsOfOneDemoNamesTheDemoAndTheStep) {
  const std::string path = WriteDamaged("nan_obs.h5", [](DemoEpisode* ep) {
    ep->obs["agent_pos"].f32[3 * kP + 2] = std::numeric_limits<float>::quiet_NaN();
  });
  EXPECT_EQ(ErrorOf<DataError>([&] { DemoDataset(path, Options("state")); }),
            path + ": /data/demo_2/obs/agent_pos: step 3 (row 3), value 2 is nan (the demonstration of seed "
                   "1002): the file is damaged; record it again with `difftop demos`");
  const std::string inf = WriteDamaged("inf_state.h5", [](DemoEpisode* ep) {
    ep->obs["object"].f32[kS + 1] = -std::numeric_limits<float>::infinity();
  });
  EXPECT_THAT(ErrorOf<DataError>([&] { DemoDataset(inf, Options("state")); }),
              HasSubstr("/data/demo_2/obs/object: step 1 (row 1), value 1 is -inf"));
}

TEST_F(DamagedDemosTest, NonFiniteOrHugeActionsNameTheDemoAndTheStep) {
  const std::string nan = WriteDamaged("nan_actions.h5", [](DemoEpisode* ep) {
    ep->actions[2 * kNa + 1] = std::numeric_limits<float>::quiet_NaN();
  });
  EXPECT_THAT(ErrorOf<DataError>([&] { DemoDataset(nan, Options("state")); }),
              HasSubstr(nan + ": /data/demo_2/actions: step 2 (row 2), value 1 is nan"));
  const std::string huge = WriteDamaged("huge_actions.h5", [](DemoEpisode* ep) { ep->actions[0] = 1e30f; });
  EXPECT_THAT(ErrorOf<DataError>([&] { DemoDataset(huge, Options("state")); }),
              HasSubstr("/data/demo_2/actions: step 0 (row 0), value 0 is 1e+30, beyond the limit 1e+06"));
}

TEST_F(DamagedDemosTest, ANumDemosThatDoesNotMatchTheGroupsIsNamed) {
  const std::string path = Write("count.h5", false, false);
  SetNumDemos(path, -1);
  EXPECT_EQ(ErrorOf<DataError>([&] { DemoDataset(path, Options("state")); }),
            path + ": /data: attribute 'num_demos' is -1, expected >= 0: the file is damaged or was edited");
  SetNumDemos(path, 3);  // five groups
  EXPECT_EQ(ErrorOf<DataError>([&] { DemoDataset(path, Options("state")); }),
            path + ": /data: attribute 'num_demos' is 3, but /data holds 5 demo_<k> groups: the file is damaged "
                   "or was edited");
  SetNumDemos(path, 7);
  EXPECT_THAT(ErrorOf<DataError>([&] { DemoDataset(path, Options("state")); }),
              HasSubstr("/data/demo_5: missing group (num_demos says 7)"));
  SetNumDemos(path, 5);
  EXPECT_EQ(DemoDataset(path, Options("state")).num_episodes(), 5);
}

}  // namespace
}  // namespace difftop
