#include "perception/farthest_point_sampling.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <stdexcept>
#include <string>

#include "perception/pcl_bridge.h"

namespace difftop {
namespace {

using PointsRef = Eigen::Ref<const Eigen::Matrix3Xf, 0, Eigen::OuterStride<>>;

// Independent lanes of the inner loop: one AVX-512 register of floats. With fewer lanes per register
// (AVX2, SSE) the compiler splits a lane group over several registers, which is just as correct.
constexpr int kLanes = 16;
// Target and largest number of points per block. Blocks are the occupied cells of a uniform grid (sized
// for ~kBlockTarget points per cell on a surface), and cells with more than kBlockMax points are cut into
// consecutive runs.
constexpr int kBlockTarget = 48;
constexpr int kBlockMax = 64;
// A block is skipped when (squared distance from the new sample to its box) * kShrink exceeds the largest
// running distance in it. kShrink < 1 absorbs float rounding of both distances (a few ulps, ~1e-6 relative),
// so skipping never changes a distance that the plain O(n * N) loop would have changed: the result is
// the same as without culling.
constexpr float kShrink = 1.0f - 1e-5f;

uint32_t FloatBits(float x) {
  uint32_t u;
  std::memcpy(&u, &x, sizeof(u));
  return u;
}

// Ordering key of a candidate: larger distance first, then lower column. For d2 >= 0 the float's bits are
// monotonic as an unsigned integer. 0 means "no candidate".
uint64_t CandidateKey(float d2, int column) {
  return (static_cast<uint64_t>(FloatBits(d2)) << 32) | (0xFFFFFFFFu - static_cast<uint32_t>(column));
}
int KeyColumn(uint64_t key) { return static_cast<int>(0xFFFFFFFFu - static_cast<uint32_t>(key)); }

// Column farthest from the centroid of the points; lowest index on ties.
int FarthestFromCentroid(const PointsRef& points) {
  const int n = static_cast<int>(points.cols());
  double cx = 0.0, cy = 0.0, cz = 0.0;
  for (int i = 0; i < n; ++i) {
    cx += points(0, i);
    cy += points(1, i);
    cz += points(2, i);
  }
  const float mx = static_cast<float>(cx / n), my = static_cast<float>(cy / n),
              mz = static_cast<float>(cz / n);
  int best = 0;
  float best_d2 = -1.0f;
  for (int i = 0; i < n; ++i) {
    const float dx = points(0, i) - mx, dy = points(1, i) - my, dz = points(2, i) - mz;
    const float d2 = dx * dx + dy * dy + dz * dz;
    if (d2 > best_d2) {
      best_d2 = d2;
      best = i;
    }
  }
  return best;
}

// Groups the points into blocks (a counting sort by grid cell, stable, so each block lists its columns in
// ascending order), lays them out block by block (each padded to a multiple of kLanes), and initializes
// the running distances and the block boxes.
void Load(const PointsRef& points, FpsWorkspace* ws) {
  const int n = static_cast<int>(points.cols());
  Eigen::Vector3f lo = points.col(0), hi = lo;
  for (int i = 1; i < n; ++i) {
    lo = lo.cwiseMin(points.col(i));
    hi = hi.cwiseMax(points.col(i));
  }
  // Cell edge for ~kBlockTarget points per cell if the points cover a surface spanning the two largest
  // extents (the usual case for depth images); any edge gives the same result, only the speed varies.
  const Eigen::Vector3f extent = hi - lo;
  std::array<double, 3> e = {extent.x(), extent.y(), extent.z()};
  std::sort(e.begin(), e.end(), std::greater<double>());
  double edge = e[0] * e[1] > 0.0 ? std::sqrt(e[0] * e[1] * kBlockTarget / n) : e[0] * kBlockTarget / n;
  int cells[3] = {1, 1, 1};
  std::int64_t total = 1;
  // Bin the points; if the occupied cells hold far fewer than kBlockTarget points on average (a volume
  // rather than a surface), enlarge the cells and bin again (at most twice).
  for (int attempt = 0; attempt < 3; ++attempt) {
    for (int pass = 0; pass < 2; ++pass) {
      total = 1;
      for (int a = 0; a < 3; ++a) {
        cells[a] = edge > 0.0 ? static_cast<int>(std::min(1024.0, std::floor(extent[a] / edge) + 1.0)) : 1;
        total *= cells[a];
      }
      if (total <= 4 * static_cast<std::int64_t>(n)) break;
      edge *= std::cbrt(static_cast<double>(total) / (4.0 * n)) * 1.01;  // at most ~4 cells per point
    }
    const float inv_edge = edge > 0.0 ? static_cast<float>(1.0 / edge) : 0.0f;
    ws->cell.resize(n);
    for (int i = 0; i < n; ++i) {
      int c = 0;
      for (int a = 2; a >= 0; --a) {
        const float t = (points(a, i) - lo[a]) * inv_edge;  // >= 0; clamped before the cast
        const int k = t < static_cast<float>(cells[a] - 1) ? static_cast<int>(t) : cells[a] - 1;
        c = c * cells[a] + k;
      }
      ws->cell[i] = c;
    }
    ws->cell_start.assign(total + 1, 0);
    std::int64_t occupied = 0;
    for (int i = 0; i < n; ++i) occupied += ws->cell_start[ws->cell[i] + 1]++ == 0;
    const double mean = static_cast<double>(n) / static_cast<double>(occupied);
    if (mean >= 0.5 * kBlockTarget || total == 1 || attempt == 2) break;
    edge *= std::sqrt(kBlockTarget / mean);
  }
  for (std::int64_t c = 0; c < total; ++c) ws->cell_start[c + 1] += ws->cell_start[c];
  ws->order.resize(n);
  ws->cell_fill.assign(ws->cell_start.begin(), ws->cell_start.end() - 1);
  for (int i = 0; i < n; ++i) ws->order[ws->cell_fill[ws->cell[i]]++] = i;

  // Blocks: the occupied cells, cut into runs of at most kBlockMax points.
  ws->block_begin.clear();
  ws->block_end.clear();
  int slots = 0;
  for (std::int64_t c = 0; c < total; ++c) {
    for (int k = ws->cell_start[c]; k < ws->cell_start[c + 1]; k += kBlockMax) {
      const int size = std::min(kBlockMax, ws->cell_start[c + 1] - k);
      ws->block_begin.push_back(k);  // a position in `order` until the layout below
      ws->block_end.push_back(k + size);
      slots += (size + kLanes - 1) / kLanes * kLanes;
    }
  }
  const int num_blocks = static_cast<int>(ws->block_begin.size());
  const int padded_blocks = (num_blocks + kLanes - 1) / kLanes * kLanes;
  ws->x.resize(slots);
  ws->y.resize(slots);
  ws->z.resize(slots);
  ws->min_d2.resize(slots);
  ws->original.resize(slots);
  ws->slot_of.resize(n);
  for (std::vector<float>* v : {&ws->block_lo_x, &ws->block_lo_y, &ws->block_lo_z, &ws->block_hi_x,
                                &ws->block_hi_y, &ws->block_hi_z, &ws->block_max}) {
    v->resize(padded_blocks);
  }
  ws->block_key.resize(padded_blocks);
  ws->block_update.resize(padded_blocks);
  int slot = 0;
  for (int b = 0; b < num_blocks; ++b) {
    const int first = ws->block_begin[b], last = ws->block_end[b];
    ws->block_begin[b] = slot;
    Eigen::Vector3f block_lo = points.col(ws->order[first]), block_hi = block_lo;
    for (int k = first; k < last; ++k) {
      const int i = ws->order[k];
      ws->x[slot] = points(0, i);
      ws->y[slot] = points(1, i);
      ws->z[slot] = points(2, i);
      ws->min_d2[slot] = std::numeric_limits<float>::max();
      ws->original[slot] = i;
      ws->slot_of[i] = slot;
      block_lo = block_lo.cwiseMin(points.col(i));
      block_hi = block_hi.cwiseMax(points.col(i));
      ++slot;
    }
    for (; (slot - ws->block_begin[b]) % kLanes != 0; ++slot) {
      ws->x[slot] = block_lo.x();
      ws->y[slot] = block_lo.y();
      ws->z[slot] = block_lo.z();
      ws->min_d2[slot] = -1.0f;  // padding: never chosen
      ws->original[slot] = -1;
    }
    ws->block_end[b] = slot;
    ws->block_lo_x[b] = block_lo.x();
    ws->block_lo_y[b] = block_lo.y();
    ws->block_lo_z[b] = block_lo.z();
    ws->block_hi_x[b] = block_hi.x();
    ws->block_hi_y[b] = block_hi.y();
    ws->block_hi_z[b] = block_hi.z();
    ws->block_max[b] = std::numeric_limits<float>::infinity();  // the first sample updates every block
    ws->block_key[b] = 0;
  }
  // Padding blocks: an infinitely far box and no candidate, so they are never updated or chosen.
  for (int b = num_blocks; b < padded_blocks; ++b) {
    ws->block_lo_x[b] = ws->block_lo_y[b] = ws->block_lo_z[b] = std::numeric_limits<float>::infinity();
    ws->block_hi_x[b] = ws->block_hi_y[b] = ws->block_hi_z[b] = std::numeric_limits<float>::infinity();
    ws->block_max[b] = -1.0f;
    ws->block_key[b] = 0;
  }
}

// Lowers the running distances of block b by the new sample (px, py, pz) and recomputes the block's
// largest running distance and its candidate key (lowest column on ties: slots ascend with columns).
void UpdateBlock(FpsWorkspace* ws, int b, float px, float py, float pz) {
  const float* __restrict x = ws->x.data();
  const float* __restrict y = ws->y.data();
  const float* __restrict z = ws->z.data();
  float* __restrict min_d2 = ws->min_d2.data();
  const int begin = ws->block_begin[b], end = ws->block_end[b];
  float lane_max[kLanes];
  for (int l = 0; l < kLanes; ++l) lane_max[l] = -1.0f;
  for (int i = begin; i < end; i += kLanes) {
    for (int l = 0; l < kLanes; ++l) {
      const float dx = x[i + l] - px, dy = y[i + l] - py, dz = z[i + l] - pz;
      const float d2 = dx * dx + dy * dy + dz * dz;
      const float m = min_d2[i + l] < d2 ? min_d2[i + l] : d2;
      min_d2[i + l] = m;
      lane_max[l] = m > lane_max[l] ? m : lane_max[l];
    }
  }
  for (int w = kLanes / 2; w > 0; w /= 2) {
    for (int l = 0; l < w; ++l) lane_max[l] = lane_max[l + w] > lane_max[l] ? lane_max[l + w] : lane_max[l];
  }
  const float max = lane_max[0];
  ws->block_max[b] = max;
  if (max < 0.0f) {  // every point of the block has been chosen
    ws->block_key[b] = 0;
    return;
  }
  int slot = begin;
  while (min_d2[slot] != max) ++slot;
  ws->block_key[b] = CandidateKey(max, ws->original[slot]);
}

void Sample(FpsWorkspace* ws, int n, int num_samples, int start, std::vector<int>* indices) {
  const int padded_blocks = static_cast<int>(ws->block_max.size());
  const int count = std::min(n, num_samples);
  int last = ws->slot_of[start];
  ws->min_d2[last] = -1.0f;
  indices->push_back(start);
  for (int s = 1; s < count; ++s) {
    const float px = ws->x[last], py = ws->y[last], pz = ws->z[last];
    {
      // Which blocks can the new sample change? Vectorized over blocks.
      const float* __restrict lx = ws->block_lo_x.data();
      const float* __restrict ly = ws->block_lo_y.data();
      const float* __restrict lz = ws->block_lo_z.data();
      const float* __restrict hx = ws->block_hi_x.data();
      const float* __restrict hy = ws->block_hi_y.data();
      const float* __restrict hz = ws->block_hi_z.data();
      const float* __restrict block_max = ws->block_max.data();
      uint8_t* __restrict update = ws->block_update.data();
      for (int b = 0; b < padded_blocks; ++b) {
        const float dx = std::max(std::max(lx[b] - px, px - hx[b]), 0.0f);
        const float dy = std::max(std::max(ly[b] - py, py - hy[b]), 0.0f);
        const float dz = std::max(std::max(lz[b] - pz, pz - hz[b]), 0.0f);
        update[b] = !((dx * dx + dy * dy + dz * dz) * kShrink > block_max[b]);
      }
    }
    for (int b = 0; b < padded_blocks; b += 8) {
      uint64_t flags;
      std::memcpy(&flags, ws->block_update.data() + b, sizeof(flags));
      while (flags != 0) {
        UpdateBlock(ws, b + std::countr_zero(flags) / 8, px, py, pz);
        flags &= flags - 1;
      }
    }
    // The block of the chosen point is refreshed by the next sample: its box holds the sample (bound 0).
    uint64_t best = 0;
    for (int b = 0; b < padded_blocks; ++b) best = std::max(best, ws->block_key[b]);
    const int column = KeyColumn(best);
    indices->push_back(column);
    last = ws->slot_of[column];
    ws->min_d2[last] = -1.0f;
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
  if (!points.allFinite()) throw std::invalid_argument("FarthestPointSample: points must be finite");
  indices->clear();
  if (n == 0 || num_samples == 0) return;
  const int start = start_index == kFpsStartFarthestFromCentroid ? FarthestFromCentroid(points) : start_index;
  Load(points, ws);
  indices->reserve(num_samples);
  Sample(ws, n, num_samples, start, indices);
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
