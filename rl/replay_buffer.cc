#include "rl/replay_buffer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include "core/errors.h"

namespace difftop {
namespace {

int64_t ImageBytes(const CameraDims& c) { return static_cast<int64_t>(c.height) * c.width * 3; }

// The reference's bounds on a priority: TD errors clamped at 1e4, plus 1e-6 so that no start starves.
constexpr double kMaxTdError = 1e4;
constexpr double kPriorityEps = 1e-6;
// The ring's smallest size (slots); it doubles whenever the stored steps outgrow it.
constexpr int64_t kMinSlots = 1024;

int64_t SlotsFor(int64_t steps) {
  int64_t n = kMinSlots;
  while (n < steps) n *= 2;
  return n;
}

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

ReplayBuffer::ReplayBuffer(ObsDims dims, int action_dim, int64_t capacity_steps, ReplaySampling sampling)
    : dims_(std::move(dims)), action_dim_(action_dim), capacity_steps_(capacity_steps), sampling_(sampling) {
  if (action_dim < 1) throw std::invalid_argument("ReplayBuffer: action_dim must be >= 1");
  if (capacity_steps < 1) throw std::invalid_argument("ReplayBuffer: capacity_steps must be >= 1");
  if (dims_.point_rows > 0)
    throw std::invalid_argument("ReplayBuffer: point clouds are not supported (state, rgb)");
  CheckValid(sampling_.per, "ReplayBuffer (per)");
  if (sampling_.horizon < 1) throw std::invalid_argument("ReplayBuffer: the sampling horizon must be >= 1");
  if (prioritized()) tree_ = PriorityTree(kMinSlots, sampling_.per.alpha);
}

void ReplayBuffer::Add(RlEpisode episode) {
  CheckEpisode(episode, dims_, action_dim_);
  const int length = episode.length();
  const int64_t first_id = next_id_;
  double priority = 1.0;
  if (prioritized()) {
    // The largest priority before the episode arrives (the reference's max over the stored priorities).
    if (tree_.max_priority() > 0.0) priority = tree_.max_priority();
    Reserve(num_steps_ + length);
  }
  num_steps_ += length;
  next_id_ += length;
  episodes_.push_back(std::move(episode));
  first_ids_.push_back(first_id);
  if (prioritized()) {
    const int starts = std::max(0, length - sampling_.horizon + 1);
    for (int t = 0; t < length; ++t) tree_.Set(Slot(first_id + t), t < starts ? priority : 0.0);
  }
  Evict();
}

void ReplayBuffer::Evict() {
  while (num_steps_ > capacity_steps_ && episodes_.size() > 1) {
    const int length = episodes_.front().length();
    if (prioritized()) {
      for (int t = 0; t < length; ++t) tree_.Set(Slot(first_ids_.front() + t), 0.0);
    }
    num_steps_ -= length;
    episodes_.pop_front();
    first_ids_.pop_front();
  }
}

void ReplayBuffer::Reserve(int64_t steps) {
  if (steps <= tree_.leaves()) return;
  // A ring of twice the size (or more) holds the stored ids in new slots: rebuild it from their priorities.
  PriorityTree grown(SlotsFor(steps), sampling_.per.alpha);
  for (int64_t id = next_id_ - num_steps_; id < next_id_; ++id) {
    const double p = tree_.priority(Slot(id));
    if (p > 0.0) grown.Set(id & (grown.leaves() - 1), p);
  }
  tree_ = std::move(grown);
}

void ReplayBuffer::CheckPrioritized(const char* who) const {
  if (!prioritized())
    throw std::logic_error(std::string("ReplayBuffer::") + who +
                           ": the buffer samples uniformly (per.alpha 0)");
}

std::pair<int, int> ReplayBuffer::LocateId(int64_t id) const {
  const int e =
      static_cast<int>(std::upper_bound(first_ids_.begin(), first_ids_.end(), id) - first_ids_.begin()) - 1;
  if (e < 0 || id >= first_ids_[e] + episodes_[e].length())
    throw std::invalid_argument("ReplayBuffer: step " + std::to_string(id) + " is not stored (evicted?)");
  return {e, static_cast<int>(id - first_ids_[e])};
}

void ReplayBuffer::UpdatePriorities(const std::vector<int64_t>& starts, const Eigen::VectorXd& td_errors) {
  CheckPrioritized("UpdatePriorities");
  if (static_cast<int64_t>(starts.size()) != td_errors.size())
    throw std::invalid_argument("ReplayBuffer::UpdatePriorities: one TD error per start");
  for (std::size_t b = 0; b < starts.size(); ++b) {
    const auto [e, t] = LocateId(starts[b]);
    if (t + sampling_.horizon > episodes_[e].length())
      throw std::invalid_argument("ReplayBuffer::UpdatePriorities: step " + std::to_string(starts[b]) +
                                  " starts no sequence of the horizon");
    const double td = td_errors(static_cast<Eigen::Index>(b));
    if (!(td >= 0.0)) throw std::invalid_argument("ReplayBuffer::UpdatePriorities: NaN or negative TD error");
    tree_.Set(Slot(starts[b]), std::min(td, kMaxTdError) + kPriorityEps);
  }
}

double ReplayBuffer::Priority(int e, int t) const {
  CheckPrioritized("Priority");
  if (e < 0 || e >= num_episodes() || t < 0 || t >= episodes_[e].length())
    throw std::out_of_range("ReplayBuffer::Priority: no step (" + std::to_string(e) + ", " +
                            std::to_string(t) + ")");
  return tree_.priority(Slot(first_ids_[e] + t));
}

double ReplayBuffer::Probability(int e, int t) const {
  if (Priority(e, t) == 0.0) return 0.0;  // also checks (e, t)
  return tree_.mass(Slot(first_ids_[e] + t)) / tree_.total();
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

void ReplayBuffer::ShapeBatch(int batch_size, int horizon, SequenceBatch* out) const {
  out->obs.resize(horizon + 1);
  out->actions.resize(horizon);
  out->rewards.resize(horizon);
  for (int k = 0; k <= horizon; ++k) out->obs[k].Resize(dims_, batch_size, 1);
  for (int k = 0; k < horizon; ++k) {
    out->actions[k].resize(action_dim_, batch_size);
    out->rewards[k].resize(1, batch_size);
  }
  out->starts.resize(batch_size);
}

void ReplayBuffer::CopySequence(int e, int t, int horizon, int b, SequenceBatch* out) const {
  const RlEpisode& ep = episodes_[e];
  for (int k = 0; k <= horizon; ++k) CopyObsSample(ep.obs, t + k, dims_, b, &out->obs[k]);
  for (int k = 0; k < horizon; ++k) {
    out->actions[k].col(b) = ep.actions.col(t + k);
    out->rewards[k](0, b) = ep.rewards(t + k);
  }
  out->starts[b] = first_ids_[e] + t;
}

void ReplayBuffer::Sample(int batch_size, int horizon, Rng* rng, SequenceBatch* out) const {
  if (horizon < 1 || batch_size < 1)
    throw std::invalid_argument("ReplayBuffer::Sample: batch and horizon >= 1");
  if (prioritized()) {
    if (horizon != sampling_.horizon) {
      throw std::invalid_argument("ReplayBuffer::Sample: horizon " + std::to_string(horizon) +
                                  ", but the priorities are those of horizon " +
                                  std::to_string(sampling_.horizon));
    }
    SamplePrioritized(batch_size, rng, out);
  } else {
    SampleUniform(batch_size, horizon, rng, out);
  }
}

void ReplayBuffer::SampleUniform(int batch_size, int horizon, Rng* rng, SequenceBatch* out) const {
  // Prefix sums of the starts per episode, then one binary search per draw.
  std::vector<int64_t> cumulative(episodes_.size() + 1, 0);
  for (std::size_t e = 0; e < episodes_.size(); ++e) {
    cumulative[e + 1] = cumulative[e] + std::max(0, episodes_[e].length() - horizon + 1);
  }
  const int64_t total = cumulative.back();
  if (total == 0)
    throw std::logic_error("ReplayBuffer::Sample: no episode holds " + std::to_string(horizon) + " steps");
  ShapeBatch(batch_size, horizon, out);
  out->weights.resize(0, 0);
  for (int b = 0; b < batch_size; ++b) {
    const int64_t draw = static_cast<int64_t>(rng->UniformInt(static_cast<uint64_t>(total)));
    const int e =
        static_cast<int>(std::upper_bound(cumulative.begin(), cumulative.end(), draw) - cumulative.begin()) -
        1;
    CopySequence(e, static_cast<int>(draw - cumulative[e]), horizon, b, out);
  }
}

void ReplayBuffer::SamplePrioritized(int batch_size, Rng* rng, SequenceBatch* out) const {
  const int horizon = sampling_.horizon;
  const double total = tree_.total();
  if (!(total > 0.0))
    throw std::logic_error("ReplayBuffer::Sample: no episode holds " + std::to_string(horizon) + " steps");
  ShapeBatch(batch_size, horizon, out);
  // The ring holds ids [oldest, next_id_): slot s is the id congruent to s at or after the oldest.
  const int64_t oldest = first_ids_.front(), mask = tree_.leaves() - 1;
  std::vector<double> mass(batch_size);
  for (int b = 0; b < batch_size; ++b) {
    const int64_t slot = tree_.Find(rng->Uniform() * total);
    const int64_t id = oldest + ((slot - oldest) & mask);
    const auto [e, t] = LocateId(id);
    CopySequence(e, t, horizon, b, out);
    mass[b] = tree_.mass(slot);
  }
  // w_b = (N P(b))^-beta over the batch's largest (the reference's normalization).
  const double n = static_cast<double>(NumStarts(horizon)), beta = sampling_.per.beta;
  std::vector<double> w(batch_size);
  double w_max = 0.0;
  for (int b = 0; b < batch_size; ++b) {
    w[b] = std::pow(n * mass[b] / total, -beta);
    w_max = std::max(w_max, w[b]);
  }
  out->weights.resize(1, batch_size);
  for (int b = 0; b < batch_size; ++b) out->weights(0, b) = static_cast<float>(w[b] / w_max);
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
  if (prioritized()) SavePriorities(group);
}

void ReplayBuffer::SavePriorities(const h5::Group& group) const {
  // Every stored step's priority in time order, and the ring's layout (the oldest id, the slots, the
  // horizon), from which Load rebuilds the same tree.
  std::vector<double> priorities;
  priorities.reserve(num_steps_);
  for (int64_t id = next_id_ - num_steps_; id < next_id_; ++id)
    priorities.push_back(tree_.priority(Slot(id)));
  group.Write("priorities", priorities, {num_steps_});
  const std::vector<int64_t> ring = {next_id_ - num_steps_, tree_.leaves(), sampling_.horizon};
  group.Write("priority_ring", ring, {3});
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
  h5::Array<double> priorities;
  h5::Array<int64_t> ring;
  if (prioritized()) {
    const auto fail = [&](const std::string& what) {
      throw DataError({group.file_path()}, group.path() + "/" + what);
    };
    if (!group.HasDataset("priorities")) {
      fail(
          "priorities: missing (the buffer was saved by a run that sampled uniformly, per.alpha 0); resume "
          "with that run's config");
    }
    priorities = group.Read<double>("priorities", {steps});
    ring = group.Read<int64_t>("priority_ring", {3});
    if (ring.data[2] != sampling_.horizon) {
      fail("priority_ring: priorities of horizon " + std::to_string(ring.data[2]) + ", this buffer samples " +
           std::to_string(sampling_.horizon) + " steps");
    }
    const int64_t slots = ring.data[1];
    if (ring.data[0] < 0 || slots < std::max(steps, kMinSlots) || (slots & (slots - 1)) != 0)
      fail("priority_ring: not a ring of a power of two slots >= the stored steps");
    for (const double p : priorities.data) {
      if (!(p >= 0.0) || !std::isfinite(p)) fail("priorities: NaN, infinite or negative priority");
    }
  }
  episodes_.clear();
  first_ids_.clear();
  next_id_ = prioritized() ? ring.data[0] : 0;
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
    first_ids_.push_back(next_id_);
    next_id_ += n;
  }
  if (prioritized()) {
    tree_ = PriorityTree(ring.data[1], sampling_.per.alpha);
    for (int64_t i = 0; i < steps; ++i) tree_.Set(Slot(ring.data[0] + i), priorities.data[i]);
  }
}

}  // namespace difftop
