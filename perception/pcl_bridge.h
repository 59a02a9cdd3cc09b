#pragma once
/// Internal to perception/: the only place that includes PCL headers. Nothing here mentions PCL or Eigen
/// types; data crosses as std::vector<float> and plain numbers.
///
/// Why a separate translation unit: Debian's libpcl is compiled for baseline x86-64, where Eigen allocates
/// heap memory (pcl::PointCloud buffers among it) with plain malloc/free, 16-byte aligned. difftop builds
/// with -march=native, where Eigen (AVX-512) allocates with its own 64-byte aligned malloc, which stores the
/// original pointer before each block. A cloud buffer that libpcl allocates (pcl::VoxelGrid resizes its
/// output) and our code frees, or the reverse, corrupts the heap (measured: a segfault freeing the voxel
/// output). EIGEN_MAX_ALIGN_BYTES=16 does not help: Eigen 3.4 keeps its 64-byte heap scheme. So
/// pcl_bridge.cc is compiled for libpcl's ISA (perception/CMakeLists.txt; checked by an #error), every PCL
/// object is created and destroyed inside it, and no other file may include PCL headers: the inline PCL
/// templates they would instantiate would then exist with two memory ABIs in one program. Eigen's own heap
/// functions are renamed inside pcl_bridge.cc (where they are not inlined, as at -O1, the linker would
/// otherwise keep one copy of them for the whole program). Checked with nm, in the Release and in the
/// sanitizer build: the bridge's object shares only std::string, std::vector<int>, shared_ptr, exception,
/// DataError and fixed-size Eigen::Vector4f symbols with the other objects, none of which allocates
/// through Eigen.

#include <memory>
#include <string>
#include <vector>

namespace difftop::pcl_bridge {

/// PCL clouds and the voxel filter, reused across calls. Created and destroyed in pcl_bridge.cc.
struct VoxelGridState;
struct VoxelGridStateDeleter {
  void operator()(VoxelGridState* state) const;
};
using VoxelGridStatePtr = std::unique_ptr<VoxelGridState, VoxelGridStateDeleter>;
VoxelGridStatePtr NewVoxelGridState();

/// pcl::VoxelGrid with cubic voxels of edge leaf_m on the n points at `points`, `stride` floats each: 3
/// (x, y, z) or 6 (x, y, z, r, g, b with colours as byte values 0..255). Writes the voxel centroids in the
/// same layout to *out (colours: PCL's mean, truncated to a byte), in PCL's order (sorted by voxel index).
/// The points must be finite.
void VoxelGridFilter(const float* points, int n, int stride, float leaf_m, VoxelGridState* state,
                     std::vector<float>* out);

/// pcl::io::savePCDFileBinary of n points of `stride` floats (3: pcl::PointXYZ; 6: pcl::PointXYZRGB, colours
/// as byte values 0..255). Throws DataError "<path>: cannot write PCD file ..." on failure.
void SavePcdBinary(const std::string& path, const std::vector<float>& points, int stride);

/// Reads a PCD file with x, y, z and optionally rgb / rgba fields; returns the stride (3 or 6, colours as
/// byte values) and fills *points. Throws DataError when the file is missing, unreadable or lacks x, y, z.
int LoadPcd(const std::string& path, std::vector<float>* points);

/// pcl::FarthestPointSampling<pcl::PointXYZ> with the given seed on n = xyz.size() / 3 points; requires
/// 0 < num_samples < n.
std::vector<int> FarthestPointSampling(const std::vector<float>& xyz, int num_samples, unsigned int seed);

}  // namespace difftop::pcl_bridge
