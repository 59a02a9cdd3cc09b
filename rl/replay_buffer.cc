#include "rl/replay_buffer.h"

#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <string>

#include "core/errors.h"

namespace difftop {
namespace {

int64_t ImageBytes(const CameraDims& c) { return static_cast<int64_t>(c.height) * c.width * 3; }

void CheckEpisode(const RlEpisode& e, const ObsDims& dims, int action_dim) {
  const int T = e.length();
  auto fail = [&](const std::string& what) { throw std::invalid_argument("ReplayBuffer::Add: " + what); };
  if (e.actions.rows() != action_dim)
    fail("actions have " + std::to_string(e.actions.rows()) + " rows, expected " +
         std::to_string(action_dim));
  if (e.rewards.size() != T)
    fail("rewards: " + std::to_string(e.rewards.size()) + " for " + std::to_string(T) + " actions");
  if (e.obs.batch_size != T + 1 || e.obs.n_obs != 1) {
    fail("obs: " + std::to_string(e.obs.batch_size) + " frames for " + std::to_string(T) +
         " actions (expected T + 1)");
  }
  if (e.obs.proprio.rows() != dims.proprio_dim || e.obs.proprio.cols() != T + 1) fail("obs.proprio shape");
  if (dims.state_dim > 0 && (e.obs.state.rows() != dims.state_dim || e.obs.state.cols() != T + 1)) {
    fail("obs.state shape");
  }
  if (e.obs.rgb.size() != dims.cameras.size()) fail("obs.rgb: wrong number of cameras");
  for (std::size_t c = 0; c < dims.cameras.size(); ++c) {
    if (static_cast<int64_t>(e.obs.rgb[c].size()) != ImageBytes(dims.cameras[c]) * (T + 1))
      fail("obs.rgb size");
  }
  if (!e.rewards.allFinite() || !e.actions.allFinite()) fail("non-finite reward or action");
}

}  // namespace

void CopyObsSample(const ObsBatch& src, int src_index, const ObsDims& dims, int dst_index, ObsBatch* dst) {
  dst->proprio.col(dst_index) = src.proprio.col(src_index);
  if (dims.state_dim > 0) dst->state.col(dst_index) = src.state.col(src_index);
  for (std::size_t c = 0; c < dims.cameras.size(); ++c) {
    const int64_t n = ImageBytes(dims.cameras[c]);
    std::memcpy(dst->rgb[c].data() + n * dst_index, src.rgb[c].data() + n * src_index, n);
  }
}

ReplayBuffer::ReplayBuffer(ObsDims dims, int action_dim, int64_t capacity_steps)
    : dims_(std::move(dims)), action_dim_(action_dim), capacity_steps_(capacity_steps) {
  if (action_dim < 1) throw std::invalid_argument("ReplayBuffer: action_dim must be >= 1");
  if (capacity_steps < 1) throw std::invalid_argument("ReplayBuffer: capacity_steps must be >= 1");
  if (dims_.point_rows > 0)
    throw std::invalid_argument("ReplayBuffer: point clouds are not supported (state, rgb)");
}

void ReplayBuffer::Add(RlEpisode episode) {
  CheckEpisode(episode, dims_, action_dim_);
  num_steps_ += episode.length();
  episodes_.push_back(std::move(episode));
  Evict();
}

void ReplayBuffer::Evict() {
  while (num_steps_ > capacity_steps_ && episodes_.size() > 1) {
    num_steps_ -= episodes_.front().length();
    episodes_.pop_front();
  }
}

int64_t ReplayBuffer::NumStarts(int horizon) const {
  int64_t n = 0;
  for (const RlEpisode& e : episodes_) n += std::max(0, e.length() - horizon + 1);
  return n;
}

std::pair<int, int> ReplayBuffer::Locate(int64_t k, int horizon) const {
  for (int e = 0; e < num_episodes(); ++e) {
    const int64_t n = std::max(0, episodes_[e].length() - horizon + 1);
    if (k < n) return {e, static_cast<int>(k)};
    k -= n;
  }
  throw std::logic_error("ReplayBuffer::Locate: start out of range");
}

void ReplayBuffer::Sample(int batch_size, int horizon, Rng* rng, SequenceBatch* out) const {
  if (horizon < 1 || batch_size < 1)
    throw std::invalid_argument("ReplayBuffer::Sample: batch and horizon >= 1");
  // Prefix sums of the starts per episode, then one binary search per draw.
  std::vector<int64_t> cumulative(episodes_.size() + 1, 0);
  for (std::size_t e = 0; e < episodes_.size(); ++e) {
    cumulative[e + 1] = cumulative[e] + std::max(0, episodes_[e].length() - horizon + 1);
  }
  const int64_t total = cumulative.back();
  if (total == 0)
    throw std::logic_error("ReplayBuffer::Sample: no episode holds " + std::to_string(horizon) + " steps");
  out->obs.resize(horizon + 1);
  out->actions.resize(horizon);
  out->rewards.resize(horizon);
  for (int k = 0; k <= horizon; ++k) out->obs[k].Resize(dims_, batch_size, 1);
  for (int k = 0; k < horizon; ++k) {
    out->actions[k].resize(action_dim_, batch_size);
    out->rewards[k].resize(1, batch_size);
  }
  for (int b = 0; b < batch_size; ++b) {
    const int64_t draw = static_cast<int64_t>(rng->UniformInt(static_cast<uint64_t>(total)));
    const int e =
        static_cast<int>(std::upper_bound(cumulative.begin(), cumulative.end(), draw) - cumulative.begin()) -
        1;
    const int t = static_cast<int>(draw - cumulative[e]);
    const RlEpisode& ep = episodes_[e];
    for (int k = 0; k <= horizon; ++k) CopyObsSample(ep.obs, t + k, dims_, b, &out->obs[k]);
    for (int k = 0; k < horizon; ++k) {
      out->actions[k].col(b) = ep.actions.col(t + k);
      out->rewards[k](0, b) = ep.rewards(t + k);
    }
  }
}

void ReplayBuffer::Save(const h5::Group& group) const {
  std::vector<int64_t> lengths;
  int64_t frames = 0;
  for (const RlEpisode& e : episodes_) {
    lengths.push_back(e.length());
    frames += e.length() + 1;
  }
  const int64_t E = num_episodes();
  group.Write("lengths", lengths, {E});
  Eigen::MatrixXf actions(action_dim_, num_steps_), proprio(dims_.proprio_dim, frames),
      state(dims_.state_dim, frames);
  Eigen::VectorXf rewards(num_steps_);
  std::vector<std::vector<uint8_t>> rgb(dims_.cameras.size());
  int64_t s = 0, f = 0;
  for (const RlEpisode& e : episodes_) {
    actions.middleCols(s, e.length()) = e.actions;
    rewards.segment(s, e.length()) = e.rewards;
    proprio.middleCols(f, e.length() + 1) = e.obs.proprio;
    if (dims_.state_dim > 0) state.middleCols(f, e.length() + 1) = e.obs.state;
    for (std::size_t c = 0; c < rgb.size(); ++c)
      rgb[c].insert(rgb[c].end(), e.obs.rgb[c].begin(), e.obs.rgb[c].end());
    s += e.length();
    f += e.length() + 1;
  }
  // Column-major A x N is row-major N x A: one row per step / frame.
  group.Write("actions", actions.data(), {num_steps_, action_dim_});
  group.Write("rewards", rewards.data(), {num_steps_});
  group.Write("proprio", proprio.data(), {frames, dims_.proprio_dim});
  group.Write("state", state.data(), {frames, dims_.state_dim});
  for (std::size_t c = 0; c < rgb.size(); ++c) {
    const CameraDims& cam = dims_.cameras[c];
    group.Write("rgb_" + cam.name, rgb[c], {frames, cam.height, cam.width, 3});
  }
}

void ReplayBuffer::Load(const h5::Group& group) {
  const h5::Array<int64_t> lengths = group.Read<int64_t>("lengths");
  int64_t steps = 0, frames = 0;
  for (const int64_t n : lengths.data) {
    if (n < 0) throw DataError({group.file_path()}, group.path() + "/lengths: negative episode length");
    steps += n;
    frames += n + 1;
  }
  const h5::Array<float> actions = group.Read<float>("actions", {steps, action_dim_});
  const h5::Array<float> rewards = group.Read<float>("rewards", {steps});
  const h5::Array<float> proprio = group.Read<float>("proprio", {frames, dims_.proprio_dim});
  const h5::Array<float> state = group.Read<float>("state", {frames, dims_.state_dim});
  std::vector<h5::Array<uint8_t>> rgb;
  for (const CameraDims& cam : dims_.cameras) {
    rgb.push_back(group.Read<uint8_t>("rgb_" + cam.name, {frames, cam.height, cam.width, 3}));
  }
  episodes_.clear();
  num_steps_ = 0;
  int64_t s = 0, f = 0;
  for (const int64_t n64 : lengths.data) {
    const int n = static_cast<int>(n64);
    RlEpisode e;
    e.actions = Eigen::Map<const Eigen::MatrixXf>(actions.data.data() + s * action_dim_, action_dim_, n);
    e.rewards = Eigen::Map<const Eigen::VectorXf>(rewards.data.data() + s, n);
    e.obs.Resize(dims_, n + 1, 1);
    e.obs.proprio = Eigen::Map<const Eigen::MatrixXf>(proprio.data.data() + f * dims_.proprio_dim,
                                                      dims_.proprio_dim, n + 1);
    if (dims_.state_dim > 0) {
      e.obs.state =
          Eigen::Map<const Eigen::MatrixXf>(state.data.data() + f * dims_.state_dim, dims_.state_dim, n + 1);
    }
    for (std::size_t c = 0; c < rgb.size(); ++c) {
      const int64_t bytes = ImageBytes(dims_.cameras[c]);
      e.obs.rgb[c].assign(rgb[c].data.begin() + f * bytes, rgb[c].data.begin() + (f + n + 1) * bytes);
    }
    s += n;
    f += n + 1;
    num_steps_ += n;
    episodes_.push_back(std::move(e));
  }
}

}  // namespace difftop
