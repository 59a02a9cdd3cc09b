// The contract every registered policy meets (style.md: contract tests over registries): built untrained
// from its default config, it acts in [-1, 1], saves, and loads through LoadPolicy as the same kind that
// acts bit-identically. Unknown kinds are errors that list the registered ones.
#include "apps/policy_registry.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "core/errors.h"
#include "core/rng.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;

template <class E, class F>
std::string ErrorOf(F f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return "";
}

std::string ScratchDir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("difftop_registry_" + std::to_string(::getpid()) + "_" + name);
  std::filesystem::remove_all(dir);
  return dir.string();
}

PolicyMetadata StateMetadata() {
  PolicyMetadata m;
  m.observation_mode = "state";
  m.obs_dims.proprio_dim = 6;
  m.obs_dims.state_dim = 10;
  m.action_dim = 5;
  m.task_name = "lift_cube";
  m.task_config_yaml = "name: lift_cube\n";
  m.train_seeds = {0, 1};
  return m;
}

std::vector<Observation> RandomObservations(int n, uint64_t seed) {
  Rng rng(seed);
  std::vector<Observation> out(n);
  for (Observation& o : out) {
    o.proprio = Eigen::VectorXf::NullaryExpr(6, [&] { return static_cast<float>(rng.Uniform(-1, 1)); });
    o.state = Eigen::VectorXf::NullaryExpr(10, [&] { return static_cast<float>(rng.Uniform(-1, 1)); });
  }
  return out;
}

class PolicyContract : public ::testing::TestWithParam<std::string> {};

TEST_P(PolicyContract, SavesLoadsAndActsIdentically) {
  const std::unique_ptr<Policy> policy = MakePolicy(GetParam(), "", StateMetadata());
  EXPECT_EQ(policy->kind(), GetParam());
  EXPECT_EQ(policy->observation_mode(), "state");
  EXPECT_EQ(policy->action_dim(), 5);
  const std::string dir = ScratchDir(GetParam());
  policy->Save(dir);
  const std::unique_ptr<Policy> loaded = LoadPolicy(dir);
  EXPECT_EQ(loaded->kind(), GetParam());
  const std::vector<Observation> obs = RandomObservations(20, 3);
  for (uint64_t seed : {11, 12}) {
    policy->Reset(seed);
    loaded->Reset(seed);
    for (const Observation& o : obs) {
      const Eigen::VectorXf a = policy->Act(o), b = loaded->Act(o);
      ASSERT_EQ(a.size(), 5);
      EXPECT_EQ(a, b);
      EXPECT_TRUE(a.allFinite());
      EXPECT_LE(a.cwiseAbs().maxCoeff(), 1.0f);
    }
  }
  std::filesystem::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(Registry, PolicyContract, ::testing::ValuesIn(RegisteredPolicyNames()),
                         [](const auto& info) { return info.param; });

TEST(PolicyRegistry, UnknownKindsListTheRegisteredOnes) {
  EXPECT_THAT(ErrorOf<ConfigError>([] { TrainPolicy("bc_transformer", TrainRequest{}); }),
              HasSubstr("--policy: unknown policy 'bc_transformer' (registered: bc"));
  const std::string dir = ScratchDir("foreign");
  std::filesystem::create_directories(dir);
  {
    CheckpointWriter w(dir + "/checkpoint.h5");
    w.SetMetadata("policy_kind", "alien");
    w.Commit();
  }
  EXPECT_THAT(ErrorOf<DataError>([&] { LoadPolicy(dir); }),
              HasSubstr("/metadata/policy_kind: 'alien' is not a registered policy"));
  EXPECT_THAT(ErrorOf<DataError>([&] { LoadPolicy(dir + "/missing"); }), HasSubstr("checkpoint.h5"));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace difftop
