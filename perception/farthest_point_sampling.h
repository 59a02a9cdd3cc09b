#pragma once
/// Farthest-point sampling (FPS): picks a subset of points that covers a cloud evenly, the standard
/// down-sampling step in front of point-cloud encoders (PointNet and friends).
///
///   difftop::FpsWorkspace ws;
///   std::vector<int> idx;
///   difftop::FarthestPointSample(cloud, 1024, &ws, &idx);   // cloud: 3 x n, idx: exactly 1024 indices
///
/// Algorithm (deterministic, no randomness):
///  - The first sample is the point farthest from the centroid of the cloud (or `start_index` when given).
///  - Each next sample is the point whose distance to the samples chosen so far is largest. Distances are
///    squared Euclidean distances in float; ties are broken by the lowest column index. A point is never
///    chosen twice while unchosen points remain, even when points coincide.
///  - When the cloud has fewer than `num_samples` points (n < num_samples), all n points are ordered by
///    FPS and then repeated cyclically: indices[j] = indices[j % n]. With n == 0 the result is empty.
/// The output therefore always has exactly num_samples entries (for n > 0), and its first k entries are
/// the FPS sample of size k.
///
/// Implementation: the classic loop (a running minimum distance per point, O(n * num_samples)) over
/// structure-of-arrays float buffers, written as 16 independent lanes so that the compiler vectorizes it
/// (AVX-512 with -O3 -march=native), plus exact culling: the points are binned into blocks (occupied cells
/// of a uniform grid, <= 64 points each) with bounding boxes, and a block whose box is farther from the
/// new sample than the largest running distance inside it is skipped, since no distance in it could
/// drop. The bound carries a 1e-5 relative margin for float rounding, so the result is the one the plain
/// loop gives (tests compare it with a scalar reference, ties included). After the first few samples only
/// the blocks near the new sample are touched. The next sample is the maximum of one 64-bit key per block,
/// (distance bits << 32) | ~column, which also encodes the lowest-index tie-break.
///
/// Speed, one core of the project's machine kind (AMD EPYC 2.1 GHz, shared by other jobs, so +-30%;
/// ./build/difftop_bench --benchmark_filter=pointcloud/), uniform random points in a 0.8 x 0.8 x 0.1 m slab
/// to 1024 samples:
///                      2000 points   7000 points
///   ours (culling)       0.19 ms       0.70 ms
///   plain loop           0.85 ms       2.4 ms      (the same code without culling, measured once)
///   PCL 1.13             3.0 ms       12-15 ms
/// On surfaces (depth images) culling helps more: 5300 tabletop points -> 1024 take ~0.35 ms.
/// pcl::FarthestPointSampling (pcl/filters/farthest_point_sampling.h) is therefore not used, also because
///  (a) it is seeded from std::random_device unless setSeed() is called and picks its start point with
///      std::uniform_int_distribution, whose output is implementation-defined (style.md forbids both), and
///  (b) it is not exact-N: it throws when num_samples > n and returns the input order, not an FPS order,
///      when num_samples == n.
/// Given the same start point it picks the same samples as ours (tested). PclFarthestPointSample() wraps it
/// for that comparison and for the benchmark.
///
/// Thread-safety: the functions are reentrant; a workspace must not be shared between threads.

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace difftop {

/// Scratch for FarthestPointSample (its layout is internal): grows to the largest cloud seen and is then
/// reused, so repeated calls at the same size do not allocate.
struct FpsWorkspace {
  // Points regrouped by block (the occupied cells of a uniform grid), each block padded to a multiple of
  // the lane count.
  std::vector<float> x, y, z;
  std::vector<float> min_d2;  // running squared distance to the chosen set; -1 once chosen, and for padding
  std::vector<int> original;  // column of each slot (-1: padding)
  std::vector<int> slot_of;   // slot of each column
  std::vector<int> cell, cell_start, cell_fill, order;  // counting sort by grid cell
  // Per block: slots [begin, end), bounding box, largest running distance, best candidate, update flag.
  std::vector<int> block_begin, block_end;
  std::vector<float> block_lo_x, block_lo_y, block_lo_z, block_hi_x, block_hi_y, block_hi_z, block_max;
  std::vector<uint64_t> block_key;
  std::vector<uint8_t> block_update;
};

/// Start from the point farthest from the centroid (lowest index on ties).
inline constexpr int kFpsStartFarthestFromCentroid = -1;

/// Farthest-point sampling of the columns of `points` (3 x n, any unit, any frame). Writes exactly
/// `num_samples` column indices into *indices (fewer only when n == 0: then *indices is empty), following
/// the rules in the file comment. `start_index` is kFpsStartFarthestFromCentroid or a column in [0, n).
/// Throws std::invalid_argument when num_samples < 0, start_index is out of range or a coordinate is not
/// finite.
void FarthestPointSample(const Eigen::Ref<const Eigen::Matrix3Xf, 0, Eigen::OuterStride<>>& points,
                         int num_samples, FpsWorkspace* ws, std::vector<int>* indices,
                         int start_index = kFpsStartFarthestFromCentroid);

/// Convenience form with a temporary workspace.
std::vector<int> FarthestPointSample(const Eigen::Matrix3Xf& points, int num_samples,
                                     int start_index = kFpsStartFarthestFromCentroid);

/// PCL's pcl::FarthestPointSampling<pcl::PointXYZ> with a fixed seed, for benchmarks and cross-checks
/// only: requires 0 < num_samples < n (PCL throws or returns the input order otherwise; here that is a
/// std::invalid_argument). Its start point is drawn by std::mt19937(seed) with
/// std::uniform_int_distribution, so it is reproducible on one standard library only.
std::vector<int> PclFarthestPointSample(const Eigen::Matrix3Xf& points, int num_samples, unsigned int seed);

}  // namespace difftop
