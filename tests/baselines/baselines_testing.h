#pragma once
// Test helpers for the learned policies: a scratch directory per test and small synthetic demonstration
// files in every observation mode, whose actions are a fixed smooth function of the observations (so a
// policy can fit them).

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "apps/policies.h"
#include "baselines/bc.h"
#include "core/demo_file.h"

namespace difftop::testing {

/// A fixture whose tests each get an empty directory (removed afterwards).
class ScratchDirTest : public ::testing::Test {
 protected:
  void SetUp() override;
  void TearDown() override;
  std::string Path(const std::string& name) const;

 private:
  std::filesystem::path dir_;
};

struct ToyDemoOptions {
  int episodes = 4;
  int steps = 6;  // per episode
  int action_dim = 3;
  bool rgb = true;  // rgb_front, image_size x image_size
  int image_size = 16;
  bool points = true;  // points, num_points x 3
  int num_points = 24;
  std::string task = "toy_task";
};

/// Writes a demonstration file: proprio (6) moves along a per-episode direction, object state (4) is a
/// per-episode constant, images and points are functions of both, and a_t = tanh(W [p_t; s]) in [-1, 1].
/// Seeds are 500 + episode.
void WriteToyDemos(const std::string& path, const ToyDemoOptions& options = {});

/// A small state BC (latent 8, one hidden layer of 16 in the encoder and the head, the given horizon
/// and n_action_steps) trained for `steps` steps on the toy demonstrations at `demos` (WriteToyDemos),
/// without progress output; saved into `dir` unless it is empty. The base of the dependents' tests.
std::unique_ptr<BcPolicy> TrainToyBc(const std::string& demos, const std::string& dir, int steps,
                                     int horizon = 4, int n_action_steps = 2);

/// The policy of class P in checkpoint directory `dir`, loaded through the project's registry.
template <class P>
std::unique_ptr<P> LoadAs(const std::string& dir) {
  return LoadLearnedPolicy<P>(Policies(), dir);
}
/// `difftop train` for the policy class P (the registry's generic train); *summary gets the summary.
template <class P>
std::unique_ptr<P> TrainAs(const TrainRequest& request, TrainSummary* summary = nullptr) {
  TrainedPolicy trained = TrainLearnedPolicy<P>(Policies(), request);
  if (summary != nullptr) *summary = trained.summary;
  return std::unique_ptr<P>(static_cast<P*>(trained.policy.release()));
}
/// The frozen base in checkpoint directory `dir` (the registry's LoadBase).
inline BasePolicy LoadBase(const std::string& dir) { return Policies().LoadBase(dir); }
/// <root>/policy/configs/<name>.yaml
std::string DiffTopConfigPath(const std::string& name = "difftop");

/// what() of the E that f() throws, or "" if it throws none.
template <class E, class F>
std::string ErrorOf(F f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return "";
}

}  // namespace difftop::testing
