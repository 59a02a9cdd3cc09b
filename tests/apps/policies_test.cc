// The contract every registered policy meets (a contract test over the registry): built untrained from
// its default config, it acts in [-1, 1], its named parameter groups cover the flat parameter vector,
// it saves and loads through the registry as the same kind that acts bit-identically, and it loads as a
// frozen base exactly when its entry says it can serve as one. Unknown kinds are errors that list the
// registered ones.
#include "apps/policies.h"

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
  const PolicyEntry& entry = Policies().Get(GetParam());
  const std::unique_ptr<LearnedPolicy> policy = Policies().Make(GetParam(), "", StateMetadata());
  EXPECT_EQ(policy->kind(), GetParam());
  EXPECT_EQ(policy->observation_mode(), "state");
  EXPECT_EQ(policy->action_dim(), 5);
  // The parameter groups tile the flat vector, and Set / Get round-trip it.
  const nn::Vector<float> theta = policy->GetParameters();
  nn::Index covered = 0;
  for (const nn::ParameterTensor& t : policy->parameter_tensors()) covered += t.size();
  EXPECT_EQ(covered, theta.size());
  EXPECT_EQ(policy->parameter_groups().num_parameters(), theta.size());
  policy->SetParameters(theta);
  EXPECT_EQ(policy->GetParameters(), theta);
  EXPECT_THROW(policy->SetParameters(nn::Vector<float>::Zero(theta.size() + 1)), std::invalid_argument);
  const std::string dir = ScratchDir(GetParam());
  policy->Save(dir);
  const std::unique_ptr<Policy> loaded = Policies().Load(dir);
  EXPECT_EQ(loaded->kind(), GetParam());
  if (entry.can_be_base) {
    EXPECT_EQ(Policies().LoadBase(dir).policy->kind(), GetParam());
  } else {
    EXPECT_THAT(ErrorOf<DataError>([&] { Policies().LoadBase(dir); }),
                HasSubstr("cannot serve as a base policy (base policies: bc, bc_rnn, diffusion)"));
  }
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

INSTANTIATE_TEST_SUITE_P(Registry, PolicyContract, ::testing::ValuesIn(Policies().names()),
                         [](const auto& info) { return info.param; });

TEST(PolicyRegistry, UnknownKindsListTheRegisteredOnes) {
  EXPECT_THAT(ErrorOf<ConfigError>([] { Policies().Train("bc_transformer", TrainRequest{}); }),
              HasSubstr("--policy: unknown policy 'bc_transformer' (registered: bc"));
  const std::string dir = ScratchDir("foreign");
  std::filesystem::create_directories(dir);
  {
    CheckpointWriter w(dir + "/checkpoint.h5");
    w.SetMetadata("policy_kind", "alien");
    w.Commit();
  }
  EXPECT_THAT(ErrorOf<DataError>([&] { Policies().Load(dir); }),
              HasSubstr("/metadata/policy_kind: 'alien' is not a registered policy"));
  EXPECT_THAT(ErrorOf<DataError>([&] { Policies().Load(dir + "/missing"); }), HasSubstr("checkpoint.h5"));
  PolicyRegistry twice;
  twice.Add(Policies().entries()[0]);
  EXPECT_THROW(twice.Add(Policies().entries()[0]), std::invalid_argument);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace difftop
