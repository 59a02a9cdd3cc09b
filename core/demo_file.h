#pragma once
/// Demonstration files (HDF5), in a robomimic-like layout that h5py and robomimic-style tools read:
///
///   /data                      attrs: env_meta (the resolved task YAML: the environment can be rebuilt
///                              from the file alone), task, format ("difftop-demos"), format_version,
///                              num_demos, total (samples), attempted, dropped, obs_keys (comma-separated),
///                              and cache_key when the writer gave one (apps/runner.h: what made the file)
///   /data/demo_<k>             attrs: seed, success (0/1), num_samples, mode (the expert's strategy)
///   /data/demo_<k>/actions     (T, na) float32, normalized actions in [-1, 1]
///   /data/demo_<k>/states      (T, S) float64, the full simulator state before each action (Env::FlatState)
///   /data/demo_<k>/rewards     (T,) float32
///   /data/demo_<k>/dones       (T,) uint8 (1 on the last step)
///   /data/demo_<k>/obs/agent_pos   (T, 6) float32 proprioception (envs/robot.h)
///   /data/demo_<k>/obs/object      (T, D) float32 privileged task state
///   /data/demo_<k>/obs/rgb_<cam>   (T, H, W, 3) uint8
///   /data/demo_<k>/obs/depth_<cam> (T, H, W) float32, metres (+inf: no hit)
///   /data/demo_<k>/obs/points      (T, N, 3 or 6) float32 (x, y, z [, r, g, b])
///
/// obs[t] is the observation before actions[t]. Demonstrations are numbered 0..num_demos-1 contiguously.
/// Every dataset carries its checksum (core/h5.h), which ReadDemoEpisode verifies.
/// Reading a truncated, damaged or foreign file throws DataError naming the file and the dataset.
///
/// Writing is atomic (core/atomic_file.h): DemoWriter builds the file in memory (h5::File::CreateInMemory)
/// and Finish() writes it to a temporary file beside the target and renames it into place, so an
/// existing file at the path stays intact until the new one is complete, and a recording that fails
/// (a full disk included) or is killed leaves it untouched. The file is held in memory until Finish.

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/atomic_file.h"
#include "core/h5.h"

namespace difftop {

inline constexpr const char* kDemoFormat = "difftop-demos";
inline constexpr int kDemoFormatVersion = 1;

/// One observation array of an episode: T steps of `step_shape` each, stored as float or uint8.
struct ObsArray {
  h5::Shape step_shape;          // per-step shape, e.g. {84, 84, 3}
  std::vector<float> f32;        // used when !is_uint8
  std::vector<uint8_t> u8;       // used when is_uint8
  bool is_uint8 = false;
  int64_t steps() const;
  int64_t step_size() const { return h5::NumElements(step_shape); }
};

/// An episode being recorded or read back.
struct DemoEpisode {
  uint64_t seed = 0;
  bool success = false;
  std::string mode;
  int action_dim = 0;
  int state_dim = 0;
  std::vector<float> actions;   // T * action_dim, row-major
  std::vector<double> states;   // T * state_dim
  std::vector<float> rewards;   // T
  std::vector<uint8_t> dones;   // T
  std::map<std::string, ObsArray> obs;
  int64_t num_samples() const { return static_cast<int64_t>(rewards.size()); }
  /// Appends one float observation step (creating the key on first use; the shape must not change).
  void AppendObs(const std::string& key, const h5::Shape& step_shape, const float* data);
  void AppendObs(const std::string& key, const h5::Shape& step_shape, const uint8_t* data);
};

/// Summary of a file, without reading the bulk data.
struct DemoFileInfo {
  std::string path;
  std::string task;
  std::string env_meta;
  int num_demos = 0;
  int64_t total = 0;
  int attempted = 0;
  int dropped = 0;
  std::vector<std::string> obs_keys;
  std::string cache_key;  // "" when the writer gave none
  struct Episode {
    uint64_t seed;
    bool success;
    int64_t num_samples;
    std::string mode;
  };
  std::vector<Episode> episodes;
  /// Shape and dtype of every dataset of demo_0, by path relative to the demo group.
  std::map<std::string, h5::DatasetInfo> datasets;
};

class DemoWriter {
 public:
  /// Starts the file in a temporary file beside `path` (an existing file at `path` is not touched).
  /// `env_meta` is the resolved task YAML.
  DemoWriter(const std::string& path, const std::string& task, const std::string& env_meta);
  /// Stores /data.attrs['cache_key'] (what made the file, for a cache to check before reuse).
  void SetCacheKey(const std::string& key);
  /// Writes the episode as data/demo_<next index>.
  void Write(const DemoEpisode& episode);
  /// Writes the totals, closes the file and renames it to `path`. `attempted` counts every rollout, kept
  /// or not. Without Finish (an error, an exception) the temporary file is removed.
  void Finish(int attempted, int dropped);
  int num_written() const { return num_; }

 private:
  AtomicFile out_;  // declared first: destroyed after file_ has closed the temporary file
  h5::File file_;
  int num_ = 0;
  int64_t total_ = 0;
  std::vector<std::string> obs_keys_;
};

/// Reads the summary; DataError for a missing, truncated or foreign file.
DemoFileInfo ReadDemoFileInfo(const std::string& path);
/// Reads demo k fully (all obs keys, or only `obs_keys` when not empty), verifying the checksums.
DemoEpisode ReadDemoEpisode(const std::string& path, int k, const std::vector<std::string>& obs_keys = {});
/// The same from the file `path` already opened: h5::File::Open checks the whole-file digest, so a reader
/// of many episodes opens the file once and passes it here.
DemoFileInfo ReadDemoFileInfo(const h5::File& file, const std::string& path);
DemoEpisode ReadDemoEpisode(const h5::File& file, const std::string& path, int k,
                            const std::vector<std::string>& obs_keys = {});
/// Reads the whole file (every dataset of every demonstration, verifying the checksums) and returns its
/// summary; DataError naming the file and the first damaged dataset.
DemoFileInfo VerifyDemoFile(const std::string& path);

}  // namespace difftop
