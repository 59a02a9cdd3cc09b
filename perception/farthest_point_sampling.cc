#include "perception/farthest_point_sampling.h"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>

#include "perception/pcl_bridge.h"

namespace difftop {
namespace {

// Independent lanes of the inner loop: one AVX-512 register of floats. With fewer lanes per register
// (AVX2, SSE) the compiler splits a lane group over several registers, which is just as correct.
constexpr int kLanes = 16;

// Index of the point of `ws` (n valid entries) farthest from their centroid; lowest index on ties.
int FarthestFromCentroid(const FpsWorkspace& ws, int n) {
  double cx = 0.0, cy = 0.0, cz = 0.0;
  for (int i = 0; i < n; ++i) {
    cx += ws.x[i];
    cy += ws.y[i];
    cz += ws.z[i];
  }
  const float mx = static_cast<float>(cx / n), my = static_cast<float>(cy / n), mz = static_cast<float>(cz / n);
  int best = 0;
  float best_d2 = -1.0f;
  for (int i = 0; i < n; ++i) {
    const float dx = ws.x[i] - mx, dy = ws.y[i] - my, dz = ws.z[i] - mz;
    const float d2 = dx * dx + dy * dy + dz * dz;
    if (d2 > best_d2) {
      best_d2 = d2;
      best = i;
    }
  }
  return best;
}

// The FPS loop over the padded buffers of `ws`; writes min(n, num_samples) indices starting with `start`.
void SampleLoaded(FpsWorkspace* ws, int n, int num_samples, int start, std::vector<int>* indices) {
  const int n_pad = static_cast<int>(ws->x.size());
  const float* __restrict x = ws->x.data();
  const float* __restrict y = ws->y.data();
  const float* __restrict z = ws->z.data();
  float* __restrict min_d2 = ws->min_d2.data();
  const int count = std::min(n, num_samples);
  int last = start;
  min_d2[last] = -1.0f;
  indices->push_back(last);
  for (int s = 1; s < count; ++s) {
    const float px = x[last], py = y[last], pz = z[last];
    // Per-lane running maximum of min_d2 and its index. Chosen points and padding hold -1, so they
    // never beat the initial -0.5 and are never chosen again.
    float best[kLanes];
    int best_i[kLanes];
    for (int l = 0; l < kLanes; ++l) {
      best[l] = -0.5f;
      best_i[l] = 0;
    }
    for (int i = 0; i < n_pad; i += kLanes) {
      for (int l = 0; l < kLanes; ++l) {
        const float dx = x[i + l] - px, dy = y[i + l] - py, dz = z[i + l] - pz;
        const float d2 = dx * dx + dy * dy + dz * dz;
        const float m = min_d2[i + l] < d2 ? min_d2[i + l] : d2;
        min_d2[i + l] = m;
        const bool better = m > best[l];  // strict: within a lane the lowest index wins ties
        best[l] = better ? m : best[l];
        best_i[l] = better ? i + l : best_i[l];
      }
    }
    int winner = best_i[0];
    float winner_d2 = best[0];
    for (int l = 1; l < kLanes; ++l) {
      if (best[l] > winner_d2 || (best[l] == winner_d2 && best_i[l] < winner)) {
        winner_d2 = best[l];
        winner = best_i[l];
      }
    }
    last = winner;
    min_d2[last] = -1.0f;
    indices->push_back(last);
  }
}

}  // namespace

void FarthestPointSample(const Eigen::Ref<const Eigen::Matrix3Xf, 0, Eigen::OuterStride<>>& points,
                         int num_samples, FpsWorkspace* ws, std::vector<int>* indices, int start_index) {
  if (num_samples < 0) {
    throw std::invalid_argument("FarthestPointSample: num_samples = " + std::to_string(num_samples) +
                                ", expected >= 0");
  }
  const int n = static_cast<int>(points.cols());
  if (start_index != kFpsStartFarthestFromCentroid && (start_index < 0 || start_index >= n)) {
    throw std::invalid_argument("FarthestPointSample: start_index = " + std::to_string(start_index) +
                                ", expected -1 or an index in [0, " + std::to_string(n) + ")");
  }
  indices->clear();
  if (n == 0 || num_samples == 0) return;
  const int n_pad = (n + kLanes - 1) / kLanes * kLanes;
  ws->x.resize(n_pad);
  ws->y.resize(n_pad);
  ws->z.resize(n_pad);
  ws->min_d2.resize(n_pad);
  for (int i = 0; i < n; ++i) {
    ws->x[i] = points(0, i);
    ws->y[i] = points(1, i);
    ws->z[i] = points(2, i);
    ws->min_d2[i] = std::numeric_limits<float>::max();
  }
  for (int i = n; i < n_pad; ++i) {
    ws->x[i] = ws->y[i] = ws->z[i] = 0.0f;
    ws->min_d2[i] = -1.0f;
  }
  const int start = start_index == kFpsStartFarthestFromCentroid ? FarthestFromCentroid(*ws, n) : start_index;
  indices->reserve(num_samples);
  SampleLoaded(ws, n, num_samples, start, indices);
  // Fewer points than samples: repeat the FPS order cyclically.
  for (int j = n; j < num_samples; ++j) indices->push_back((*indices)[j % n]);
}

std::vector<int> FarthestPointSample(const Eigen::Matrix3Xf& points, int num_samples, int start_index) {
  FpsWorkspace ws;
  std::vector<int> indices;
  FarthestPointSample(points, num_samples, &ws, &indices, start_index);
  return indices;
}

std::vector<int> PclFarthestPointSample(const Eigen::Matrix3Xf& points, int num_samples, unsigned int seed) {
  const int n = static_cast<int>(points.cols());
  if (num_samples <= 0 || num_samples >= n) {
    throw std::invalid_argument("PclFarthestPointSample: num_samples = " + std::to_string(num_samples) +
                                ", expected 0 < num_samples < " + std::to_string(n));
  }
  return pcl_bridge::FarthestPointSampling(std::vector<float>(points.data(), points.data() + points.size()),
                                           num_samples, seed);
}

}  // namespace difftop
