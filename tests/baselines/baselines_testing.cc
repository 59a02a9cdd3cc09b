#include "tests/baselines/baselines_testing.h"

#include "core/paths.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>

#include "core/rng.h"

namespace difftop::testing {

void ScratchDirTest::SetUp() {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  dir_ = std::filesystem::temp_directory_path() /
         ("difftop_test_" + std::to_string(::getpid()) + "_" + info->test_suite_name() + "_" + info->name());
  std::filesystem::remove_all(dir_);
  std::filesystem::create_directories(dir_);
}

void ScratchDirTest::TearDown() { std::filesystem::remove_all(dir_); }

std::string ScratchDirTest::Path(const std::string& name) const { return (dir_ / name).string(); }

void WriteToyDemos(const std::string& path, const ToyDemoOptions& o) {
  DemoWriter writer(path, o.task, "name: " + o.task + "\n");
  Rng wrng(77);
  Eigen::MatrixXf W(o.action_dim, 10);
  for (Eigen::Index i = 0; i < W.size(); ++i) W.data()[i] = static_cast<float>(wrng.Uniform(-0.8, 0.8));
  for (int e = 0; e < o.episodes; ++e) {
    Rng rng(1000 + e);
    DemoEpisode ep;
    ep.seed = 500 + e;
    ep.success = true;
    ep.action_dim = o.action_dim;
    ep.state_dim = 1;
    Eigen::VectorXf s(4), dir(6), p(6);
    for (int i = 0; i < 4; ++i) s[i] = static_cast<float>(rng.Uniform(-1, 1));
    for (int i = 0; i < 6; ++i) {
      dir[i] = static_cast<float>(rng.Uniform(-0.1, 0.1));
      p[i] = static_cast<float>(rng.Uniform(-0.5, 0.5));
    }
    Eigen::MatrixXf cloud(3, o.num_points);
    for (Eigen::Index i = 0; i < cloud.size(); ++i)
      cloud.data()[i] = static_cast<float>(rng.Uniform(-0.1, 0.1));
    for (int t = 0; t < o.steps; ++t) {
      Eigen::VectorXf x(10);
      x << p, s;
      const Eigen::VectorXf a = (W * x).array().tanh().matrix();
      ep.actions.insert(ep.actions.end(), a.data(), a.data() + a.size());
      ep.states.push_back(t);
      ep.rewards.push_back(0.0f);
      ep.dones.push_back(t + 1 == o.steps);
      ep.AppendObs("agent_pos", {6}, p.data());
      ep.AppendObs("object", {4}, s.data());
      if (o.rgb) {
        std::vector<uint8_t> img(o.image_size * o.image_size * 3);
        for (int y = 0; y < o.image_size; ++y) {
          for (int xx = 0; xx < o.image_size; ++xx) {
            for (int k = 0; k < 3; ++k) {
              const double v =
                  0.5 + 0.25 * s[k] + 0.2 * std::sin(0.4 * xx + 3 * p[0]) * std::cos(0.3 * y + 3 * p[1]);
              img[(y * o.image_size + xx) * 3 + k] = static_cast<uint8_t>(std::clamp(v, 0.0, 1.0) * 255);
            }
          }
        }
        ep.AppendObs("rgb_front", {o.image_size, o.image_size, 3}, img.data());
      }
      if (o.points) {
        Eigen::MatrixXf pts = cloud;
        pts.colwise() += p.head<3>() + 0.2f * s.head<3>();
        ep.AppendObs("points", {o.num_points, 3}, pts.data());
      }
      p += dir;
    }
    writer.Write(ep);
  }
  writer.Finish(o.episodes, 0);
}

std::unique_ptr<BcPolicy> TrainToyBc(const std::string& demos, const std::string& dir, int steps, int horizon,
                                     int n_action_steps) {
  BcConfig c;
  c.encoder.latent_dim = 8;
  c.encoder.state.hidden_dims = {16};
  c.head.hidden_dims = {16};
  c.horizon = horizon;
  c.n_action_steps = n_action_steps;
  c.train.steps = steps;
  c.train.val_fraction = 0.0;
  const DemoDataset data(demos, BcPolicy::DatasetOptions(c, "state"));
  auto bc = std::make_unique<BcPolicy>(c, MakePolicyMetadata("bc", "", "state", data, "toy_task", "name: toy_task\n"));
  TrainOptions run;
  run.progress = false;
  bc->Train(data, run);
  if (!dir.empty()) bc->Save(dir);
  return bc;
}

std::string DiffTopConfigPath(const std::string& name) { return RepoRoot() + "/policy/configs/" + name + ".yaml"; }

}  // namespace difftop::testing
