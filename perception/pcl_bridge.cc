// Compiled for baseline x86-64 like Debian's libpcl, so that Eigen allocates PCL clouds the way libpcl does
// (see pcl_bridge.h and perception/CMakeLists.txt).
//
// Eigen's heap functions are inline functions (and function templates on the element type) with the same
// mangled names in every object, and the linker keeps one copy of each for the whole program: where the
// compiler does not inline them (the -O1 sanitizer build, scripts/sanitize.sh), this file's calls went to
// the -march=native copies, so a cloud buffer was allocated by the 64-byte scheme and freed by plain free()
// (ASan: "attempting free on address which was not malloc()-ed" in Fill, from VoxelGridFilter and
// SavePcdBinary). Renamed here, before any Eigen header, this file's copies are its own in every build.
#define handmade_aligned_malloc pcl_bridge_handmade_aligned_malloc
#define handmade_aligned_free pcl_bridge_handmade_aligned_free
#define handmade_aligned_realloc pcl_bridge_handmade_aligned_realloc
#define aligned_malloc pcl_bridge_aligned_malloc
#define aligned_free pcl_bridge_aligned_free
#define aligned_realloc pcl_bridge_aligned_realloc
#define conditional_aligned_malloc pcl_bridge_conditional_aligned_malloc
#define conditional_aligned_free pcl_bridge_conditional_aligned_free
#define conditional_aligned_realloc pcl_bridge_conditional_aligned_realloc
#define aligned_new pcl_bridge_aligned_new
#define aligned_delete pcl_bridge_aligned_delete
#define conditional_aligned_new pcl_bridge_conditional_aligned_new
#define conditional_aligned_delete pcl_bridge_conditional_aligned_delete
#define conditional_aligned_realloc_new pcl_bridge_conditional_aligned_realloc_new
#define conditional_aligned_new_auto pcl_bridge_conditional_aligned_new_auto
#define conditional_aligned_realloc_new_auto pcl_bridge_conditional_aligned_realloc_new_auto
#define conditional_aligned_delete_auto pcl_bridge_conditional_aligned_delete_auto

#include "perception/pcl_bridge.h"

#include <pcl/PCLPointCloud2.h>
#include <pcl/conversions.h>
#include <pcl/exceptions.h>
#include <pcl/filters/farthest_point_sampling.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <cmath>
#include <cstdint>
#include <filesystem>

#include "core/errors.h"

#if EIGEN_DEFAULT_ALIGN_BYTES != 16 || !EIGEN_MALLOC_ALREADY_ALIGNED
#error \
    "pcl_bridge.cc must be compiled with libpcl's Eigen memory ABI (plain malloc, 16 bytes): see pcl_bridge.h"
#endif

namespace difftop::pcl_bridge {

struct VoxelGridState {
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz_in{new pcl::PointCloud<pcl::PointXYZ>};
  pcl::PointCloud<pcl::PointXYZ> xyz_out;
  pcl::PointCloud<pcl::PointXYZRGB>::Ptr rgb_in{new pcl::PointCloud<pcl::PointXYZRGB>};
  pcl::PointCloud<pcl::PointXYZRGB> rgb_out;
  pcl::VoxelGrid<pcl::PointXYZ> xyz_grid;
  pcl::VoxelGrid<pcl::PointXYZRGB> rgb_grid;
};

void VoxelGridStateDeleter::operator()(VoxelGridState* state) const { delete state; }

VoxelGridStatePtr NewVoxelGridState() { return VoxelGridStatePtr(new VoxelGridState); }

namespace {

uint8_t ToByte(float c) { return static_cast<uint8_t>(std::lround(c)); }

void Fill(const float* points, std::size_t n, pcl::PointCloud<pcl::PointXYZ>* cloud) {
  cloud->resize(n);
  for (std::size_t i = 0; i < n; ++i)
    (*cloud)[i] = pcl::PointXYZ(points[3 * i], points[3 * i + 1], points[3 * i + 2]);
}

void Fill(const float* points, std::size_t n, pcl::PointCloud<pcl::PointXYZRGB>* cloud) {
  cloud->resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const float* q = points + 6 * i;
    pcl::PointXYZRGB& p = (*cloud)[i];
    p.x = q[0];
    p.y = q[1];
    p.z = q[2];
    p.r = ToByte(q[3]);
    p.g = ToByte(q[4]);
    p.b = ToByte(q[5]);
    p.a = 255;
  }
}

void Drain(const pcl::PointCloud<pcl::PointXYZ>& cloud, std::vector<float>* out) {
  out->resize(3 * cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    (*out)[3 * i] = cloud[i].x;
    (*out)[3 * i + 1] = cloud[i].y;
    (*out)[3 * i + 2] = cloud[i].z;
  }
}

void Drain(const pcl::PointCloud<pcl::PointXYZRGB>& cloud, std::vector<float>* out) {
  out->resize(6 * cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    float* q = out->data() + 6 * i;
    const pcl::PointXYZRGB& p = cloud[i];
    q[0] = p.x;
    q[1] = p.y;
    q[2] = p.z;
    q[3] = p.r;
    q[4] = p.g;
    q[5] = p.b;
  }
}

template <class PointT>
void RunGrid(const float* points, std::size_t n, float leaf_m, typename pcl::PointCloud<PointT>::Ptr& in,
             pcl::PointCloud<PointT>* out, pcl::VoxelGrid<PointT>* grid, std::vector<float>* result) {
  Fill(points, n, in.get());
  in->is_dense = true;  // skip PCL's per-point finiteness check
  grid->setLeafSize(leaf_m, leaf_m, leaf_m);
  grid->setInputCloud(in);
  grid->filter(*out);
  Drain(*out, result);
}

template <class PointT>
void Save(const std::string& path, const std::vector<float>& points, int stride,
          pcl::PointCloud<PointT>* cloud) {
  Fill(points.data(), points.size() / stride, cloud);
  cloud->is_dense = true;
  for (const PointT& p : *cloud)
    cloud->is_dense = cloud->is_dense && std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z);
  int status = 0;
  try {
    status = pcl::io::savePCDFileBinary(path, *cloud);
  } catch (const pcl::PCLException& e) {
    throw DataError({path, 0, 0}, std::string("cannot write PCD file: ") + e.what());
  }
  if (status != 0)
    throw DataError({path, 0, 0}, "cannot write PCD file (PCL status " + std::to_string(status) + ")");
}

}  // namespace

void VoxelGridFilter(const float* points, int n, int stride, float leaf_m, VoxelGridState* state,
                     std::vector<float>* out) {
  if (stride == 3) {
    // x, y, z are all a PointXYZ holds: PCL's xyz-only centroid path gives the same points, faster than
    // its generic all-fields path.
    state->xyz_grid.setDownsampleAllData(false);
    RunGrid<pcl::PointXYZ>(points, n, leaf_m, state->xyz_in, &state->xyz_out, &state->xyz_grid, out);
  } else {
    RunGrid<pcl::PointXYZRGB>(points, n, leaf_m, state->rgb_in, &state->rgb_out, &state->rgb_grid, out);
  }
}

void SavePcdBinary(const std::string& path, const std::vector<float>& points, int stride) {
  if (stride == 3) {
    pcl::PointCloud<pcl::PointXYZ> cloud;
    Save(path, points, stride, &cloud);
  } else {
    pcl::PointCloud<pcl::PointXYZRGB> cloud;
    Save(path, points, stride, &cloud);
  }
}

int LoadPcd(const std::string& path, std::vector<float>* points) {
  if (!std::filesystem::is_regular_file(path)) throw DataError({path, 0, 0}, "PCD file not found");
  pcl::PCLPointCloud2 blob;
  int status = 0;
  try {
    status = pcl::io::loadPCDFile(path, blob);
  } catch (const pcl::PCLException& e) {
    throw DataError({path, 0, 0}, std::string("not a readable PCD file: ") + e.what());
  }
  if (status != 0)
    throw DataError({path, 0, 0}, "not a readable PCD file (PCL status " + std::to_string(status) + ")");
  bool has_x = false, has_y = false, has_z = false, has_rgb = false;
  for (const pcl::PCLPointField& f : blob.fields) {
    has_x = has_x || f.name == "x";
    has_y = has_y || f.name == "y";
    has_z = has_z || f.name == "z";
    has_rgb = has_rgb || f.name == "rgb" || f.name == "rgba";
  }
  if (!(has_x && has_y && has_z)) throw DataError({path, 0, 0}, "PCD file has no x, y, z fields");
  if (has_rgb) {
    pcl::PointCloud<pcl::PointXYZRGB> cloud;
    pcl::fromPCLPointCloud2(blob, cloud);
    Drain(cloud, points);
    return 6;
  }
  pcl::PointCloud<pcl::PointXYZ> cloud;
  pcl::fromPCLPointCloud2(blob, cloud);
  Drain(cloud, points);
  return 3;
}

std::vector<int> FarthestPointSampling(const std::vector<float>& xyz, int num_samples, unsigned int seed) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  Fill(xyz.data(), xyz.size() / 3, cloud.get());
  pcl::FarthestPointSampling<pcl::PointXYZ> fps;
  fps.setInputCloud(cloud);
  fps.setSample(static_cast<std::size_t>(num_samples));
  fps.setSeed(seed);
  pcl::Indices out;
  fps.filter(out);
  return std::vector<int>(out.begin(), out.end());
}

}  // namespace difftop::pcl_bridge
