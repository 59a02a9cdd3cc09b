// The replay buffer: sequences stay inside one episode and in time order, starts are uniform, short
// episodes are never sampled, the capacity evicts the oldest episodes, and Save / Load round-trips.
#include "rl/replay_buffer.h"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace difftop
