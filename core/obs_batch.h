#pragma once
/// Batches of observation windows: the one input type of every encoder (perception/encoders.h), filled
/// either from demonstrations (core/dataset.h) or from live observations (Policy::Act).
///
///   ObsDims dims = dataset.dims();                  // what the observation mode carries, and its sizes
///   ObsBatch batch;
///   batch.Resize(dims, /*batch_size=*/1, /*n_obs=*/2);
///   for (int f = 0; f < 2; ++f) SetObsFrame(history[f], dims, /*sample=*/0, f, &batch);
///   normalizers.Apply(&batch);                      // proprio / state to the training statistics
///   encoder.Encode(batch, ctx, &z, &ws);
///
/// A window holds the n_obs most recent observations of one sample, OLDEST FIRST (frame 0 is the oldest,
/// frame n_obs - 1 the current one). Layouts, for B samples, P = proprio_dim, S = state_dim:
///   proprio  (n_obs P) x B: rows f P .. f P + P - 1 of column b = proprioception of frame f of sample b
///            (envs/robot.h: p_WG (3, metres), sin yaw, cos yaw, finger opening (metres)).
///   state    (n_obs S) x B, the same way: privileged task state (the task documents it). 0 x 0 unless
///            dims.state_dim > 0.
///   rgb[c]   camera c of dims.cameras: B n_obs images of H x W x 3 bytes, row-major (row 0 at the top),
///            image (b n_obs + f) starting at byte (b n_obs + f) H W 3. Empty unless the mode is rgb.
///   points   point_rows x (B n_obs N): point n of frame f of sample b in column (b n_obs + f) N + n; rows x,
///            y, z (metres, in the task's point-cloud frame) [, r, g, b in [0, 1]]. 0 x 0 unless the mode
///            is pointcloud.
/// These are exactly the layouts of core/observation.h stacked, so copying is a block copy per frame.
///
/// ObsBatchT<double> exists for finite-difference tests of the encoders; training and inference use
/// ObsBatch (float).

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "core/limits.h"
#include "core/nn/normalizer.h"
#include "core/observation.h"
#include "core/yaml_io.h"

namespace difftop {

/// A camera of an rgb observation and its image size in pixels.
struct CameraDims {
  std::string name;
  int height = 0;
  int width = 0;
  template <class A>
  void Serialize(A* a) {
    a->Visit("name", &name, Constraint::NonEmpty());
    a->Visit("height", &height, Constraint::Range(1, limits::kMaxImageSide));
    a->Visit("width", &width, Constraint::Range(1, limits::kMaxImageSide));
  }
};

/// What an observation mode carries and its sizes (saved in checkpoints, so a policy can be rebuilt
/// without the data). Fields of modalities the mode does not use are 0 / empty.
struct ObsDims {
  int proprio_dim = 0;              // P: every mode has proprioception (6 for the gripper)
  int state_dim = 0;                // S: privileged state, "state" mode only
  std::vector<CameraDims> cameras;  // "rgb" mode only, in the order of ObsBatch::rgb
  int point_rows = 0;               // 3 (x, y, z) or 6 (with colour), "pointcloud" mode only
  int num_points = 0;               // N, "pointcloud" mode only

  template <class A>
  void Serialize(A* a) {
    a->Visit("proprio_dim", &proprio_dim, Constraint::Range(0, limits::kMaxLayerWidth));
    a->Visit("state_dim", &state_dim, Constraint::Range(0, limits::kMaxLayerWidth));
    a->Visit("cameras", &cameras);
    a->Visit("point_rows", &point_rows, Constraint::Range(0, 6));
    a->Visit("num_points", &num_points, Constraint::Range(0, limits::kMaxPoints));
  }
  bool operator==(const ObsDims& o) const;
};

template <class T>
struct ObsBatchT {
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  int batch_size = 0;
  int n_obs = 0;
  Matrix proprio;
  Matrix state;
  std::vector<std::vector<uint8_t>> rgb;
  Matrix points;

  /// Shapes every field for `batch_size` windows of `n_obs` frames of `dims` (contents unspecified).
  /// Allocates only when a shape changes, so calling it before every fill is cheap.
  void Resize(const ObsDims& dims, int batch_size, int n_obs);
  int frames() const { return batch_size * n_obs; }
};
using ObsBatch = ObsBatchT<float>;

/// Copies one observation into frame `frame` of sample `sample` of a batch shaped by Resize(dims, ...).
/// Takes the fields `dims` names: proprio; state if state_dim > 0; the images of dims.cameras, by name;
/// points if point_rows > 0. Throws std::invalid_argument naming the field when a size differs from dims
/// or a camera is missing (the message lists the observation's cameras).
template <class T>
void SetObsFrame(const Observation& obs, const ObsDims& dims, int sample, int frame, ObsBatchT<T>* batch);

/// The inverse of SetObsFrame: frame `frame` of sample `sample` as an Observation (the fields `dims`
/// names; images get their camera name and size, no intrinsics or pose).
Observation GetObsFrame(const ObsBatch& batch, const ObsDims& dims, int sample, int frame);

/// out = the windows `windows` of `in` (indices into its batch), in that order, with every field of
/// `dims`. Allocates only when out's shape changes.
void SelectWindows(const ObsBatch& in, const ObsDims& dims, const std::vector<int>& windows, ObsBatch* out);

/// Normalization of the low-dimensional observations, per frame (the same statistics for every frame of
/// a window): proprio always, state when the mode has it. Images (scaled by the image encoder) and points
/// (metres in the task's frame) are not normalized here.
///
/// A fitted (mean/std or min/max) normalizer's output is clamped to [-kClip, kClip]. A dimension that
/// hardly moves in the demonstrations (stack_cube's base orientation: std 5e-5) is scaled by ~1e4; a
/// state the demonstrations never show (the policy knocked the base over) then reaches thousands, which
/// drove Diffusion Policy's DDIM loop to NaN. Inside the demonstrations the clamp almost never acts
/// (stack_cube's 100 demos: 10 of 83,120 values beyond 10 standard deviations, all in those dimensions).
struct ObsNormalizers {
  static constexpr double kClip = 10.0;
  nn::Normalizer proprio;
  nn::Normalizer state;  // dim 0 when the mode has no state
  /// Applies both in place; throws std::invalid_argument if the batch's rows do not match.
  template <class T>
  void Apply(ObsBatchT<T>* batch) const;
  /// Throws std::invalid_argument, starting with `who`, unless the dims are those of `dims`.
  void CheckFits(const ObsDims& dims, const std::string& who) const;
  /// Identity normalizers of `dims`' sizes (what a policy holds until training fits its own).
  static ObsNormalizers Identity(const ObsDims& dims);
};

extern template struct ObsBatchT<float>;
extern template struct ObsBatchT<double>;

}  // namespace difftop
