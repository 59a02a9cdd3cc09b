#pragma once
/// The encoders' YAML schema: one EncoderConfig (the `encoder:` map of every policy config) with the
/// common settings and one sub-map per encoder kind. Only the sub-map of the kind in use is read by
/// the encoder; the others keep their defaults.
///
///   encoder:
///     kind: auto          # auto | state | image | pointnet (auto: the observation mode's default)
///     latent_dim: 64
///     cameras: [front]    # rgb only; empty: every camera of the data
///     state: {hidden_dims: [256, 256], activation: relu, layer_norm: false}
///     image: {image_size: 84, channels: 32, kernels: [3, 3, 3, 3], strides: [2, 1, 1, 1], ...}
///     pointnet: {point_dims: [64, 128, 256], color: false, layer_norm: false, tanh: false}
///
/// The encoders are described in their headers (perception/encoders/<kind>_encoder.h); which kind fits
/// which observation mode is the registry's business (perception/encoder_registry.h).

#include <string>
#include <vector>

#include "core/limits.h"
#include "core/nn/layers.h"
#include "core/yaml_io.h"

namespace difftop {

/// EncoderConfig::kind. kAuto picks the registered default of the observation mode; the others name
/// one registered encoder each (perception/encoder_registry.cc).
enum class EncoderKind { kAuto, kState, kImage, kPointNet };
DIFFTOP_ENUM_NAMES(EncoderKind, {EncoderKind::kAuto, "auto"}, {EncoderKind::kState, "state"},
                   {EncoderKind::kImage, "image"}, {EncoderKind::kPointNet, "pointnet"})

/// perception/encoders/state_encoder.h
struct StateEncoderConfig {
  std::vector<int> hidden_dims = {256, 256};
  /// Any but identity (a linear encoder is not offered).
  nn::Activation activation = nn::Activation::kReLU;
  bool layer_norm = false;
  template <class A>
  void Serialize(A* a) {
    a->Visit("hidden_dims", &hidden_dims, Constraint::Range(1, limits::kMaxLayerWidth));
    a->Visit("activation", &activation);
    a->Visit("layer_norm", &layer_norm);
    a->Require(activation != nn::Activation::kIdentity,
               "state: activation must be one of relu, elu, mish, tanh (identity is not offered)");
  }
};

/// perception/encoders/image_encoder.h
struct ImageEncoderConfig {
  /// Square input size after resizing, pixels.
  int image_size = 84;
  /// Output channels of every conv layer, and each layer's kernel and stride (same length). Default:
  /// DrQ's 4 layers of 32 channels, 3 x 3, the first with stride 2.
  int channels = 32;
  std::vector<int> kernels = {3, 3, 3, 3};
  std::vector<int> strides = {2, 1, 1, 1};
  /// DrQ's trunk after the linear layer.
  bool layer_norm = true;
  bool tanh = true;
  /// Random-shift augmentation padding, pixels (0: off). Training only.
  int random_shift_pad = 4;
  template <class A>
  void Serialize(A* a) {
    a->Visit("image_size", &image_size, Constraint::Range(8, 1024));
    a->Visit("channels", &channels, Constraint::Range(1, limits::kMaxLayerWidth));
    a->Visit("kernels", &kernels, Constraint::Range(1, 64));
    a->Visit("strides", &strides, Constraint::Range(1, 64));
    a->Visit("layer_norm", &layer_norm);
    a->Visit("tanh", &tanh);
    a->Visit("random_shift_pad", &random_shift_pad, Constraint::Range(0, 64));
    a->Require(!kernels.empty() && kernels.size() == strides.size(),
               "image: kernels and strides need the same, non-zero number of entries (one per conv layer)");
  }
};

/// perception/encoders/pointnet_encoder.h
struct PointNetConfig {
  /// Widths of the shared per-point MLP (each Linear -> LayerNorm -> ReLU).
  std::vector<int> point_dims = {64, 128, 256};
  /// Feed r, g, b too (needs points recorded with colour: pointcloud.color in the task).
  bool color = false;
  bool layer_norm = false;  // after the final Linear
  bool tanh = false;
  template <class A>
  void Serialize(A* a) {
    a->Visit("point_dims", &point_dims, Constraint::Range(1, limits::kMaxLayerWidth));
    a->Visit("color", &color);
    a->Visit("layer_norm", &layer_norm);
    a->Visit("tanh", &tanh);
    a->Require(!point_dims.empty(), "pointnet: point_dims needs at least one width");
  }
};

struct EncoderConfig {
  EncoderKind kind = EncoderKind::kAuto;
  /// Rows of the network features (feature_dim); the proprio rows come on top.
  int latent_dim = 64;
  /// rgb: the cameras to use, in this order (empty: every camera of the data, sorted by name).
  std::vector<std::string> cameras;
  StateEncoderConfig state;
  ImageEncoderConfig image;
  PointNetConfig pointnet;
  SourceLocation where;  // of the encoder map in its YAML (for errors found when building)
  template <class A>
  void Serialize(A* a) {
    a->Location(&where);
    a->Visit("kind", &kind);
    a->Visit("latent_dim", &latent_dim, Constraint::Range(1, limits::kMaxLayerWidth));
    a->Visit("cameras", &cameras);
    a->Visit("state", &state);
    a->Visit("image", &image);
    a->Visit("pointnet", &pointnet);
  }
};

/// Where errors about `config` are located: its YAML map, or "encoder" for a config built in code.
inline SourceLocation EncoderLocation(const EncoderConfig& config) {
  return config.where.file.empty() ? SourceLocation{"encoder", 0, 0} : config.where;
}

}  // namespace difftop
