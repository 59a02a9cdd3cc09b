#include "learning/base_policy.h"

#include <deque>
#include <filesystem>
#include <span>
#include <stdexcept>

#include "learning/policy_checkpoint.h"
#include "core/checkpoint.h"
#include "core/errors.h"
#include "core/obs_batch.h"

namespace difftop {

void BaseChunkCache::Fill(ChunkedPolicy* base, const DemoDataset& data) {
  const int rows = base->horizon() * base->action_dim();
  episode_offset_.assign(data.num_episodes(), 0);
  episode_length_.assign(data.num_episodes(), 0);
  int total = 0;
  for (int e = 0; e < data.num_episodes(); ++e) {
    episode_offset_[e] = total;
    episode_length_[e] = data.episode_length(e);
    total += data.episode_length(e);
  }
  chunks_.resize(rows, total);
  DemoBatch one;
  std::deque<Observation> history;
  for (int e = 0; e < data.num_episodes(); ++e) {
    base->Reset(data.episode_seed(e));
    for (int t = 0; t < data.episode_length(e); ++t) {
      const SampleIndex s{e, t};
      data.FillBatch(std::span(&s, 1), &one);
      history.clear();
      for (int f = 0; f < one.obs.n_obs; ++f) history.push_back(GetObsFrame(one.obs, data.dims(), 0, f));
      const Eigen::MatrixXf chunk = base->PredictChunkFrom(history).cwiseMax(-1.0f).cwiseMin(1.0f);
      chunks_.col(episode_offset_[e] + t) = Eigen::Map<const Eigen::VectorXf>(chunk.data(), rows);
    }
  }
}

Eigen::Map<const Eigen::VectorXf> BaseChunkCache::chunk(const SampleIndex& s) const {
  if (s.episode < 0 || s.episode >= static_cast<int>(episode_offset_.size()) || s.t < 0 ||
      s.t >= episode_length_[s.episode]) {
    throw std::out_of_range("BaseChunkCache: no cached base chunk for episode " + std::to_string(s.episode) +
                            ", step " + std::to_string(s.t) + " (Fill it with the training data first)");
  }
  return Eigen::Map<const Eigen::VectorXf>(chunks_.col(episode_offset_[s.episode] + s.t).data(), chunks_.rows());
}

void CopyCheckpointDir(const std::string& from, const std::string& to) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::remove_all(to, ec);
  fs::create_directories(to, ec);
  if (ec) throw ConfigError({to, 0, 0}, "cannot create directory: " + ec.message());
  for (const auto& entry : fs::directory_iterator(from, ec)) {
    if (!entry.is_regular_file()) continue;
    fs::copy_file(entry.path(), fs::path(to) / entry.path().filename(), fs::copy_options::overwrite_existing,
                  ec);
    if (ec) throw ConfigError({to, 0, 0}, "cannot copy " + entry.path().string() + ": " + ec.message());
  }
  if (ec) throw DataError({from, 0, 0}, "cannot read the checkpoint directory: " + ec.message());
}

namespace {

// Whether a and b name the same directory (false if either does not exist yet).
bool SameDirectory(const std::string& a, const std::string& b) {
  std::error_code ec;
  return std::filesystem::equivalent(a, b, ec) && !ec;
}

}  // namespace

std::string StageBaseDir(const std::string& base_dir, const std::string& out_dir) {
  if (out_dir.empty()) return base_dir;
  const std::string staged = out_dir + "/base";
  if (!SameDirectory(base_dir, staged)) CopyCheckpointDir(base_dir, staged);
  return staged;
}

void SaveBaseBeside(const ChunkedPolicy& base, const std::string& source_dir, const std::string& dir) {
  const std::string target = dir + "/base";
  if (!source_dir.empty() && SameDirectory(source_dir, target)) return;
  if (!source_dir.empty()) {
    CopyCheckpointDir(source_dir, target);
  } else {
    base.Save(target);
  }
}

}  // namespace difftop
