// The replay buffer: sequences stay inside one episode and in time order, starts are uniform, short
// episodes are never sampled, the capacity evicts the oldest episodes, and Save / Load round-trips.
// Prioritized replay: frequencies follow p^alpha / sum, the importance weights are the hand-computed ones,
// new episodes get the largest priority, eviction removes priorities, alpha 0 is the uniform sampler
// draw for draw, and the priorities survive Save / Load.
#include "rl/replay_buffer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "tests/rl/rl_testing.h"

namespace difftop {
namespace {

using testing::TaggedEpisode;

ObsDims Dims() { return testing::PointEnv().dims(); }

TEST(ReplayBuffer, SequencesAreContiguousStepsOfOneEpisode) {
  ReplayBuffer buffer(Dims(), 2, 1000);
  buffer.Add(TaggedEpisode(1, 8));
  buffer.Add(TaggedEpisode(2, 12));
  Rng rng(3);
  SequenceBatch batch;
  buffer.Sample(64, 3, &rng, &batch);
  ASSERT_EQ(batch.horizon(), 3);
  ASSERT_EQ(batch.batch_size(), 64);
  ASSERT_EQ(batch.obs.size(), 4u);
  for (int b = 0; b < 64; ++b) {
    const float tag = batch.obs[0].proprio(0, b);
    const int t0 = static_cast<int>(batch.obs[0].proprio(1, b));
    const int length = tag == 1.0f ? 8 : 12;
    EXPECT_LE(t0 + 3, length);
    for (int k = 0; k <= 3; ++k) {
      EXPECT_EQ(batch.obs[k].proprio(0, b), tag);
      EXPECT_EQ(batch.obs[k].proprio(1, b), static_cast<float>(t0 + k));
      EXPECT_EQ(batch.obs[k].state(0, b), tag + t0 + k);
    }
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(batch.rewards[k](0, b), tag * 1000 + t0 + k);
      EXPECT_FLOAT_EQ(batch.actions[k](0, b), (t0 + k) / 100.0f);
    }
  }
}

TEST(ReplayBuffer, StartsAreSampledUniformlyAndShortEpisodesNever) {
  ReplayBuffer buffer(Dims(), 2, 1000);
  buffer.Add(TaggedEpisode(1, 4));  // 2 starts of horizon 3
  buffer.Add(TaggedEpisode(2, 2));  // shorter than the horizon: none
  buffer.Add(TaggedEpisode(3, 6));  // 4 starts
  EXPECT_EQ(buffer.NumStarts(3), 6);
  Rng rng(5);
  SequenceBatch batch;
  std::map<std::pair<int, int>, int> counts;
  const int n = 60000;
  buffer.Sample(n, 3, &rng, &batch);
  for (int b = 0; b < n; ++b) {
    counts[{static_cast<int>(batch.obs[0].proprio(0, b)), static_cast<int>(batch.obs[0].proprio(1, b))}]++;
  }
  ASSERT_EQ(counts.size(), 6u);
  for (const auto& [start, count] : counts) {
    EXPECT_NE(start.first, 2);
    EXPECT_NEAR(count, n / 6.0, 5 * std::sqrt(n / 6.0)) << start.first << ", " << start.second;
  }
}

TEST(ReplayBuffer, SamplingIsDeterministicForAnRng) {
  ReplayBuffer buffer(Dims(), 2, 1000);
  buffer.Add(TaggedEpisode(1, 20));
  buffer.Add(TaggedEpisode(2, 20));
  SequenceBatch a, b;
  Rng r1(9), r2(9);
  buffer.Sample(32, 5, &r1, &a);
  buffer.Sample(32, 5, &r2, &b);
  for (int k = 0; k <= 5; ++k) EXPECT_EQ(a.obs[k].proprio, b.obs[k].proprio);
}

TEST(ReplayBuffer, CapacityDropsTheOldestEpisodes) {
  ReplayBuffer buffer(Dims(), 2, 25);
  for (int tag = 0; tag < 4; ++tag) buffer.Add(TaggedEpisode(tag, 10));
  EXPECT_EQ(buffer.num_episodes(), 2);
  EXPECT_EQ(buffer.num_steps(), 20);
  EXPECT_EQ(buffer.episode(0).rewards(0), 2000.0f);
}

TEST(ReplayBuffer, EmptyBufferAndBadEpisodesAreErrors) {
  ReplayBuffer buffer(Dims(), 2, 100);
  Rng rng(1);
  SequenceBatch batch;
  EXPECT_THROW(buffer.Sample(4, 3, &rng, &batch), std::logic_error);
  RlEpisode e = TaggedEpisode(1, 5);
  e.rewards.resize(4);
  EXPECT_THROW(buffer.Add(e), std::invalid_argument);
  e = TaggedEpisode(1, 5);
  e.actions.resize(3, 5);
  EXPECT_THROW(buffer.Add(e), std::invalid_argument);
  e = TaggedEpisode(1, 5);
  e.rewards(2) = std::nanf("");
  EXPECT_THROW(buffer.Add(e), std::invalid_argument);
}

TEST(ReplayBuffer, SaveAndLoadRoundTrip) {
  testing::ScratchDir dir;
  ReplayBuffer buffer(Dims(), 2, 1000);
  buffer.Add(TaggedEpisode(1, 7));
  buffer.Add(TaggedEpisode(2, 3));
  {
    h5::File f = h5::File::Create(dir.Path("b.h5"));
    buffer.Save(f.CreateGroup("buffer"));
    f.Close();
  }
  ReplayBuffer loaded(Dims(), 2, 1000);
  loaded.Load(h5::File::Open(dir.Path("b.h5")).OpenGroup("buffer"));
  ASSERT_EQ(loaded.num_episodes(), 2);
  EXPECT_EQ(loaded.num_steps(), 10);
  for (int e = 0; e < 2; ++e) {
    EXPECT_EQ(loaded.episode(e).obs.proprio, buffer.episode(e).obs.proprio);
    EXPECT_EQ(loaded.episode(e).obs.state, buffer.episode(e).obs.state);
    EXPECT_EQ(loaded.episode(e).actions, buffer.episode(e).actions);
    EXPECT_EQ(loaded.episode(e).rewards, buffer.episode(e).rewards);
  }
  ReplayBuffer other(Dims(), 3, 1000);  // another action size
  EXPECT_THROW(other.Load(h5::File::Open(dir.Path("b.h5")).OpenGroup("buffer")), DataError);
}

ReplaySampling Per(double alpha, double beta, int horizon) {
  ReplaySampling s;
  s.per.alpha = alpha;
  s.per.beta = beta;
  s.horizon = horizon;
  return s;
}

// Tags 1 (4 steps: 2 starts of horizon 3), 2 (2 steps: none), 3 (6 steps: 4 starts).
ReplayBuffer ThreeEpisodes(const ReplaySampling& sampling) {
  ReplayBuffer buffer(Dims(), 2, 1000, sampling);
  buffer.Add(TaggedEpisode(1, 4));
  buffer.Add(TaggedEpisode(2, 2));
  buffer.Add(TaggedEpisode(3, 6));
  return buffer;
}

// The valid starts of ThreeEpisodes as (episode, step), and distinct TD errors for them.
const std::vector<std::pair<int, int>> kStarts = {{0, 0}, {0, 1}, {2, 0}, {2, 1}, {2, 2}, {2, 3}};
const std::vector<double> kTd = {0.5, 1.0, 2.0, 3.0, 0.1, 8.0};

void SetTdErrors(ReplayBuffer* buffer) {
  std::vector<int64_t> ids;
  for (const auto& [e, t] : kStarts) ids.push_back(buffer->step_id(e, t));
  buffer->UpdatePriorities(ids, Eigen::Map<const Eigen::VectorXd>(kTd.data(), 6));
}

// p^alpha / sum over kStarts with p = td + 1e-6.
std::vector<double> ExpectedProbabilities(double alpha) {
  std::vector<double> p;
  double sum = 0.0;
  for (const double td : kTd) sum += p.emplace_back(std::pow(td + 1e-6, alpha));
  for (double& x : p) x /= sum;
  return p;
}

int StartIndex(const SequenceBatch& batch, int b) {
  const int tag = static_cast<int>(batch.obs[0].proprio(0, b)),
            t = static_cast<int>(batch.obs[0].proprio(1, b));
  for (std::size_t i = 0; i < kStarts.size(); ++i) {
    if (kStarts[i].first == (tag == 1 ? 0 : tag == 2 ? 1 : 2) && kStarts[i].second == t)
      return static_cast<int>(i);
  }
  return -1;
}

TEST(PrioritizedReplay, NewEpisodesGetTheLargestPriorityAndOnlyStartsHaveOne) {
  ReplayBuffer buffer = ThreeEpisodes(Per(0.6, 0.4, 3));
  EXPECT_TRUE(buffer.prioritized());
  for (int t = 0; t < 4; ++t) EXPECT_EQ(buffer.Priority(0, t), t < 2 ? 1.0 : 0.0) << t;  // first episode: 1
  EXPECT_EQ(buffer.Priority(1, 0), 0.0);  // shorter than the horizon
  SetTdErrors(&buffer);
  EXPECT_DOUBLE_EQ(buffer.Priority(2, 3), 8.0 + 1e-6);
  buffer.Add(TaggedEpisode(4, 5));
  for (int t = 0; t < 5; ++t) EXPECT_EQ(buffer.Priority(3, t), t < 3 ? 8.0 + 1e-6 : 0.0) << t;
  // TD errors clamp at 1e4; bad ones are errors.
  buffer.UpdatePriorities({buffer.step_id(0, 0)}, Eigen::VectorXd::Constant(1, 1e9));
  EXPECT_DOUBLE_EQ(buffer.Priority(0, 0), 1e4 + 1e-6);
  EXPECT_THROW(buffer.UpdatePriorities({buffer.step_id(0, 0)}, Eigen::VectorXd::Constant(1, std::nan(""))),
               std::invalid_argument);
  EXPECT_THROW(buffer.UpdatePriorities({buffer.step_id(0, 3)}, Eigen::VectorXd::Constant(1, 1.0)),
               std::invalid_argument);  // no valid start
  EXPECT_THROW(buffer.UpdatePriorities({buffer.step_id(0, 0)}, Eigen::VectorXd(2)), std::invalid_argument);
}

TEST(PrioritizedReplay, FrequenciesFollowPriorityToTheAlpha) {
  for (const double alpha : {0.6, 1.0}) {
    ReplayBuffer buffer = ThreeEpisodes(Per(alpha, 0.4, 3));
    SetTdErrors(&buffer);
    const std::vector<double> expected = ExpectedProbabilities(alpha);
    for (std::size_t i = 0; i < kStarts.size(); ++i)
      EXPECT_NEAR(buffer.Probability(kStarts[i].first, kStarts[i].second), expected[i], 1e-12);
    Rng rng(11);
    SequenceBatch batch;
    const int n = 60000;
    buffer.Sample(n, 3, &rng, &batch);
    std::vector<int> counts(kStarts.size(), 0);
    for (int b = 0; b < n; ++b) {
      const int i = StartIndex(batch, b);
      ASSERT_GE(i, 0) << "drew no valid start";
      ASSERT_EQ(batch.starts[b], buffer.step_id(kStarts[i].first, kStarts[i].second));
      ++counts[i];
    }
    // Pearson's chi-square with 5 degrees of freedom: P(X > 20.5) = 0.001.
    double chi2 = 0.0;
    for (std::size_t i = 0; i < kStarts.size(); ++i) {
      const double e = n * expected[i];
      chi2 += (counts[i] - e) * (counts[i] - e) / e;
    }
    EXPECT_LT(chi2, 20.5) << "alpha " << alpha;
    // The uniform frequencies are far off (the test can tell them apart).
    double chi2_uniform = 0.0;
    for (std::size_t i = 0; i < kStarts.size(); ++i) {
      const double e = n / 6.0;
      chi2_uniform += (counts[i] - e) * (counts[i] - e) / e;
    }
    EXPECT_GT(chi2_uniform, 1000.0);
  }
}

TEST(PrioritizedReplay, ImportanceWeightsAreTheHandComputedOnes) {
  const double alpha = 0.6, beta = 0.4;
  ReplayBuffer buffer = ThreeEpisodes(Per(alpha, beta, 3));
  SetTdErrors(&buffer);
  const std::vector<double> p = ExpectedProbabilities(alpha);
  Rng rng(12);
  SequenceBatch batch;
  buffer.Sample(16, 3, &rng, &batch);
  ASSERT_EQ(batch.weights.rows(), 1);
  ASSERT_EQ(batch.weights.cols(), 16);
  // w_b = (N P(b))^-beta / max over the batch, N = 6 starts.
  std::vector<double> w(16);
  double w_max = 0.0;
  for (int b = 0; b < 16; ++b) {
    w[b] = std::pow(6.0 * p[StartIndex(batch, b)], -beta);
    w_max = std::max(w_max, w[b]);
  }
  for (int b = 0; b < 16; ++b) EXPECT_NEAR(batch.weights(0, b), w[b] / w_max, 1e-6) << b;
  EXPECT_FLOAT_EQ(batch.weights.maxCoeff(), 1.0f);
  // The rarest start drawn has the largest weight; beta 0 gives every weight 1.
  ReplayBuffer flat = ThreeEpisodes(Per(alpha, 0.0, 3));
  SetTdErrors(&flat);
  flat.Sample(16, 3, &rng, &batch);
  EXPECT_EQ(batch.weights, Eigen::MatrixXf::Ones(1, 16));
  EXPECT_THROW(flat.Sample(16, 2, &rng, &batch), std::invalid_argument);  // another horizon
}

TEST(PrioritizedReplay, AlphaZeroIsTheUniformSamplerDrawForDraw) {
  ReplayBuffer uniform = ThreeEpisodes(ReplaySampling{});
  ReplayBuffer alpha0 = ThreeEpisodes(Per(0.0, 0.7, 3));
  EXPECT_FALSE(alpha0.prioritized());
  EXPECT_THROW(alpha0.UpdatePriorities({0}, Eigen::VectorXd::Ones(1)), std::logic_error);
  Rng r1(13), r2(13);
  SequenceBatch a, b;
  uniform.Sample(500, 3, &r1, &a);
  alpha0.Sample(500, 3, &r2, &b);
  EXPECT_EQ(a.starts, b.starts);
  for (int k = 0; k <= 3; ++k) EXPECT_EQ(a.obs[k].proprio, b.obs[k].proprio);
  EXPECT_EQ(b.weights.size(), 0);
  EXPECT_EQ(r1.NextU64(), r2.NextU64());  // the same draws consumed
}

TEST(PrioritizedReplay, EvictionRemovesTheEvictedPriorities) {
  ReplayBuffer buffer(Dims(), 2, 25, Per(1.0, 0.4, 3));
  for (int tag = 0; tag < 4; ++tag) buffer.Add(TaggedEpisode(tag, 10));
  ASSERT_EQ(buffer.num_episodes(), 2);  // tags 2 and 3 remain
  double sum = 0.0;
  for (int e = 0; e < 2; ++e) {
    for (int t = 0; t < 10; ++t) sum += buffer.Probability(e, t);
  }
  EXPECT_NEAR(sum, 1.0, 1e-12);  // nothing of tags 0 and 1 is left in the tree
  EXPECT_NEAR(buffer.Probability(0, 0), 1.0 / 16, 1e-12);
  EXPECT_THROW(buffer.UpdatePriorities({0}, Eigen::VectorXd::Ones(1)), std::invalid_argument);  // evicted
  Rng rng(14);
  SequenceBatch batch;
  buffer.Sample(2000, 3, &rng, &batch);
  for (int b = 0; b < 2000; ++b) ASSERT_GE(batch.obs[0].proprio(0, b), 2.0f);
}

TEST(PrioritizedReplay, TheRingGrowsAndWrapsKeepingEveryPriority) {
  // 3000 steps of capacity in 100-step episodes: the ring grows past its first 1024 slots and then wraps
  // as the oldest episodes leave.
  ReplayBuffer buffer(Dims(), 2, 3000, Per(1.0, 0.4, 3));
  for (int tag = 0; tag < 80; ++tag) {
    buffer.Add(TaggedEpisode(tag, 100));
    const int e = buffer.num_episodes() - 1;
    buffer.UpdatePriorities({buffer.step_id(e, 5)}, Eigen::VectorXd::Constant(1, 100.0 + tag));
  }
  ASSERT_EQ(buffer.num_episodes(), 30);
  double sum = 0.0;
  for (int e = 0; e < 30; ++e) {
    EXPECT_DOUBLE_EQ(buffer.Priority(e, 5), 100.0 + 50 + e + 1e-6);
    for (int t = 0; t < 100; ++t) sum += buffer.Probability(e, t);
  }
  EXPECT_NEAR(sum, 1.0, 1e-9);
  Rng rng(15);
  SequenceBatch batch;
  buffer.Sample(4000, 3, &rng, &batch);
  for (int b = 0; b < 4000; ++b) {
    ASSERT_GE(batch.obs[0].proprio(0, b), 50.0f);
    ASSERT_LE(batch.obs[0].proprio(1, b), 97.0f);  // a start of horizon 3 in a 100-step episode
  }
}

TEST(PrioritizedReplay, SaveAndLoadKeepThePrioritiesAndTheDraws) {
  testing::ScratchDir dir;
  ReplayBuffer buffer(Dims(), 2, 1000, Per(0.6, 0.4, 3));
  for (int tag = 0; tag < 5; ++tag) buffer.Add(TaggedEpisode(tag, 7));
  buffer.UpdatePriorities({buffer.step_id(1, 2), buffer.step_id(4, 0)}, Eigen::Vector2d(0.25, 3.0));
  {
    h5::File f = h5::File::Create(dir.Path("b.h5"));
    buffer.Save(f.CreateGroup("buffer"));
    f.Close();
  }
  const h5::File file = h5::File::Open(dir.Path("b.h5"));
  ReplayBuffer loaded(Dims(), 2, 1000, Per(0.6, 0.4, 3));
  loaded.Load(file.OpenGroup("buffer"));
  for (int e = 0; e < 5; ++e) {
    for (int t = 0; t < 7; ++t) EXPECT_EQ(loaded.Priority(e, t), buffer.Priority(e, t)) << e << ", " << t;
  }
  Rng r1(16), r2(16);
  SequenceBatch a, b;
  buffer.Sample(64, 3, &r1, &a);
  loaded.Sample(64, 3, &r2, &b);
  EXPECT_EQ(a.starts, b.starts);
  EXPECT_EQ(a.weights, b.weights);
  EXPECT_EQ(a.obs[0].proprio, b.obs[0].proprio);
  // Later updates and episodes go on identically.
  buffer.Add(TaggedEpisode(9, 7));
  loaded.Add(TaggedEpisode(9, 7));
  EXPECT_EQ(loaded.step_id(5, 0), buffer.step_id(5, 0));
  EXPECT_EQ(loaded.Priority(5, 0), buffer.Priority(5, 0));
  // A uniform buffer ignores the priorities; a prioritized one of another horizon, or reading a uniform
  // buffer's file, is a DataError.
  ReplayBuffer uniform(Dims(), 2, 1000);
  uniform.Load(file.OpenGroup("buffer"));
  EXPECT_EQ(uniform.num_steps(), 35);
  ReplayBuffer other_horizon(Dims(), 2, 1000, Per(0.6, 0.4, 4));
  EXPECT_THROW(other_horizon.Load(file.OpenGroup("buffer")), DataError);
  {
    h5::File f = h5::File::Create(dir.Path("u.h5"));
    uniform.Save(f.CreateGroup("buffer"));
    f.Close();
  }
  try {
    loaded.Load(h5::File::Open(dir.Path("u.h5")).OpenGroup("buffer"));
    FAIL() << "loaded priorities from a uniform buffer";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("priorities"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace difftop
