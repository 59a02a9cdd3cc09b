#include "learning/policy.h"

#include <algorithm>
#include <stdexcept>

namespace difftop {

ChunkedPolicy::ChunkedPolicy(int n_obs, int horizon, int n_action_steps)
    : n_obs_(n_obs), horizon_(horizon), n_action_steps_(n_action_steps) {
  if (n_obs < 1 || horizon < 1 || n_action_steps < 1 || n_action_steps > horizon) {
    throw std::invalid_argument("ChunkedPolicy: need n_obs >= 1, horizon >= 1 and 1 <= n_action_steps <= horizon");
  }
}

Eigen::MatrixXf ChunkedPolicy::PredictChunkFrom(const std::deque<Observation>& history) {
  if (history.empty()) throw std::invalid_argument(kind() + ": PredictChunkFrom needs at least one observation");
  std::deque<Observation> window(history.end() - std::min<std::ptrdiff_t>(history.size(), n_obs_), history.end());
  while (static_cast<int>(window.size()) < n_obs_) window.push_front(window.front());
  return PredictChunk(window);
}

Eigen::MatrixXf ChunkedPolicy::PredictChunks(const ObsBatch& windows, const ObsDims& dims) {
  Eigen::MatrixXf out(horizon_ * action_dim(), windows.batch_size);
  std::deque<Observation> history;
  for (int b = 0; b < windows.batch_size; ++b) {
    history.clear();
    for (int f = 0; f < windows.n_obs; ++f) history.push_back(GetObsFrame(windows, dims, b, f));
    const Eigen::MatrixXf chunk = PredictChunkFrom(history);
    out.col(b) = Eigen::Map<const Eigen::VectorXf>(chunk.data(), chunk.size());
  }
  return out;
}

void ChunkedPolicy::Reset(uint64_t seed) {
  history_.clear();
  chunk_.resize(0, 0);
  next_ = 0;
  OnReset(seed);
}

Eigen::VectorXf ChunkedPolicy::Act(const Observation& obs) {
  history_.push_back(obs);
  while (static_cast<int>(history_.size()) < n_obs_) history_.push_front(history_.front());
  while (static_cast<int>(history_.size()) > n_obs_) history_.pop_front();
  if (chunk_.cols() == 0 || next_ >= n_action_steps_) {
    chunk_ = PredictChunk(history_);
    if (chunk_.rows() != action_dim() || chunk_.cols() != horizon_) {
      throw std::logic_error(kind() + ": PredictChunk returned " + std::to_string(chunk_.rows()) + "x" +
                             std::to_string(chunk_.cols()) + ", expected " + std::to_string(action_dim()) + "x" +
                             std::to_string(horizon_));
    }
    next_ = 0;
  }
  Eigen::VectorXf a = chunk_.col(next_++);
  for (Eigen::Index i = 0; i < a.size(); ++i) a[i] = std::clamp(a[i], -1.0f, 1.0f);
  return a;
}

}  // namespace difftop
