#pragma once
/// The only source of randomness in difftop. There is no global random state anywhere: every function
/// that needs randomness takes an Rng* explicitly. The generator is xoshiro256** seeded through
/// splitmix64, and the distributions are our own code, so a seed gives the same stream on every
/// platform and standard library (std::normal_distribution is implementation-defined).
///
///   difftop::Rng rng(42);
///   double x = rng.Uniform(-1.0, 1.0);
///   difftop::Rng child = rng.Fork(7);   // an independent stream, derived deterministically

#include <cstdint>
#include <string_view>

namespace difftop {

class Rng {
 public:
  explicit Rng(uint64_t seed = 0);

  /// 64 uniformly random bits.
  uint64_t NextU64();
  /// Uniform in [0, 1) with 53 random bits.
  double Uniform();
  /// Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  /// Uniform integer in [0, n); n > 0. Unbiased (rejection sampling).
  uint64_t UniformInt(uint64_t n);
  /// Standard normal (Box-Muller; the second value of each pair is cached).
  double Normal();
  double Normal(double mean, double stddev) { return mean + stddev * Normal(); }
  /// True with probability p.
  bool Bernoulli(double p) { return Uniform() < p; }

  /// A new generator whose stream is a deterministic function of this one's seed and `stream`; it does
  /// not advance this generator.
  Rng Fork(uint64_t stream) const;

  uint64_t seed() const { return seed_; }

 private:
  uint64_t seed_;
  uint64_t s_[4];
  bool has_cached_normal_ = false;
  double cached_normal_ = 0.0;
};

/// The splitmix64 finalizer (without its increment): a bijective 64-bit mixing function.
uint64_t Mix64(uint64_t x);

/// FNV-1a hash of a string, mixed; stable across platforms.
uint64_t HashString(std::string_view s);

/// The seed of episode `index` of `split` ("train", "eval", ...) of task `task`:
/// seeds are a pure function of their names, so train and evaluation seeds never collide and results do
/// not depend on the order or the process in which episodes run.
uint64_t EpisodeSeed(std::string_view task, std::string_view split, uint64_t index);

}  // namespace difftop
