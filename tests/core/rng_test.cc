#include "core/rng.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>

namespace difftop {
namespace {

TEST(Rng, SameSeedSameStream) {
  Rng a(123), b(123), c(124);
  bool differs = false;
  for (int i = 0; i < 100; ++i) {
    const uint64_t x = a.NextU64();
    EXPECT_EQ(x, b.NextU64());
    differs = differs || x != c.NextU64();
  }
  EXPECT_TRUE(differs);
}

TEST(Rng, KnownFirstValuesArePlatformIndependent) {
  // Pinned so that a change of generator or seeding (which would silently change every dataset and
  // result) fails here.
  Rng r(0);
  EXPECT_EQ(r.NextU64(), 0x99EC5F36CB75F2B4ULL);
}

TEST(Rng, UniformAndNormalMoments) {
  Rng r(7);
  const int n = 200000;
  double su = 0, sn = 0, sn2 = 0;
  for (int i = 0; i < n; ++i) {
    const double u = r.Uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    su += u;
    const double z = r.Normal();
    sn += z;
    sn2 += z * z;
  }
  EXPECT_NEAR(su / n, 0.5, 0.005);
  EXPECT_NEAR(sn / n, 0.0, 0.01);
  EXPECT_NEAR(sn2 / n, 1.0, 0.01);
}

TEST(Rng, UniformIntCoversRange) {
  Rng r(1);
  std::set<uint64_t> seen;
  for (int i = 0; i < 1000; ++i) {
    const uint64_t k = r.UniformInt(7);
    ASSERT_LT(k, 7u);
    seen.insert(k);
  }
  EXPECT_EQ(seen.size(), 7u);
}

TEST(Rng, ForkIsDeterministicAndDoesNotAdvance) {
  Rng r(5);
  Rng f1 = r.Fork(1), f1b = r.Fork(1), f2 = r.Fork(2);
  EXPECT_EQ(f1.NextU64(), f1b.NextU64());
  EXPECT_NE(r.Fork(1).NextU64(), f2.NextU64());
  Rng fresh(5);
  EXPECT_EQ(r.NextU64(), fresh.NextU64());
}

TEST(Rng, EpisodeSeedsSeparateSplitsAndTasks) {
  std::set<uint64_t> seeds;
  for (const char* task : {"lift_cube", "push_t"}) {
    for (const char* split : {"train", "eval"}) {
      for (uint64_t i = 0; i < 500; ++i) seeds.insert(EpisodeSeed(task, split, i));
    }
  }
  EXPECT_EQ(seeds.size(), 2000u);
  EXPECT_EQ(EpisodeSeed("lift_cube", "train", 3), EpisodeSeed("lift_cube", "train", 3));
}

}  // namespace
}  // namespace difftop
