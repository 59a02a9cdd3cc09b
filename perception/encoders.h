#pragma once
/// Encoders: a window of observations (core/obs_batch.h) -> a latent column per sample, with explicit
/// backward passes for end-to-end training (BC, BC-RNN, Diffusion, IBC, DiffTOP all use them).
///
///   EncoderConfig config = LoadYamlFile<EncoderConfig>("bc.yaml", "encoder");  // or from a policy config
///   std::unique_ptr<Encoder<float>> enc = MakeEncoder<float>(config, "rgb", dataset.dims(), /*n_obs=*/2,
///   &rng); Encoder<float>::Workspace ws;                       // one per thread, reused across calls
///   Eigen::MatrixXf z;
///   enc->Encode(batch.obs, {/*training=*/true, &rng}, &z, &ws);     // z: latent_dim() x B
///   Eigen::VectorXf grad = Eigen::VectorXf::Zero(enc->num_parameters());
///   enc->Backward(dL_dz, &ws, &grad);                   // accumulates dL/dtheta
///
/// Output layout: z = [features; proprio], where features (feature_dim() rows) come from the encoder's
/// network and proprio is the (normalized) proprioception of the window's n_obs frames, oldest first
/// (n_obs * proprio_dim rows, ObsBatch::proprio as is). latent_dim() = feature_dim() + n_obs * P.
///
/// The three encoders (each one nn::Sequential, so one flat parameter vector named like torch):
///  - StateEncoder ("state"): an MLP on [proprio of the n_obs frames; privileged state of the n_obs frames]
///    (rows n_obs P + n_obs S) -> feature_dim = latent_dim. The upper bound every table should show.
///  - ImageEncoder ("image"): DrQ / TD-MPC's CNN. Per sample, the frames of every camera are stacked on
///    channels (channel (c n_obs + f) 3 + k = colour k of frame f of camera c), each image resized with
///    OpenCV (INTER_AREA) to image_size x image_size when the camera's size differs, scaled to
///    x / 255 - 0.5; in training only (ctx.training, config.random_shift_pad > 0) shifted at random as in
///    DrQ: padded by `pad` pixels replicating the border and cropped back at an offset drawn uniformly
///    from {0 .. 2 pad}^2 per sample (one offset for all frames and cameras of a sample) from ctx.rng.
///    Then conv layers (channels, kernels[i], strides[i], no padding) each followed by ReLU, flatten
///    (channel-major), Linear -> latent_dim, then optionally LayerNorm and tanh (DrQ's trunk).
///  - PointNetEncoder ("pointnet"): the DiffTOP code's PointNet. A shared MLP on every point of every frame
///    (Linear -> LayerNorm -> ReLU for each width of point_dims, default 64, 128, 256; input x, y, z and,
///    with color, r, g, b), max-pool over the N points of each frame (nn::MaxPoolGroups; ties to the
///    lowest index), the n_obs frame features concatenated (rows f W .. f W + W - 1 = frame f), Linear ->
///    latent_dim, optionally LayerNorm and tanh.
///
/// Derivatives: Backward accumulates dL/dtheta and, when d_obs is given, writes dL/d(inputs) for the
/// continuous inputs in ObsBatch layout: proprio (every encoder: the pass-through part, plus the MLP
/// path for StateEncoder), state (StateEncoder) and points (PointNetEncoder; colour rows too when used,
/// zero otherwise). Images are bytes: no input gradient. ReLU at 0 and max-pool ties follow core/nn.
///
/// Model / workspace split and threads: an encoder is immutable in Encode / Backward (only
/// mutable_parameters() changes it); all scratch lives in the Workspace, so one encoder may serve several
/// threads with one workspace each. After the first call at a batch size nothing is allocated except
/// OpenCV's resize buffers (rgb at a size other than image_size).
///
/// Errors: MakeEncoder throws ConfigError for a kind that does not fit the observation mode or missing
/// inputs (e.g. colour asked for points recorded without it); Encode throws std::invalid_argument when
/// the batch does not match the dims the encoder was built for, and std::logic_error when augmentation
/// is on without an Rng.

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "core/nn/layer.h"
#include "core/nn/sequential.h"
#include "core/obs_batch.h"
#include "core/rng.h"
#include "core/yaml_io.h"

namespace difftop {

struct StateEncoderConfig {
  std::vector<int> hidden_dims = {256, 256};
  std::string activation = "relu";
  bool layer_norm = false;
  template <class A>
  void Serialize(A* a) {
    a->Visit("hidden_dims", &hidden_dims, Constraint::Positive());
    a->Visit("activation", &activation, Constraint::OneOf({"relu", "elu", "mish", "tanh"}));
    a->Visit("layer_norm", &layer_norm);
  }
};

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
    a->Visit("channels", &channels, Constraint::Positive());
    a->Visit("kernels", &kernels, Constraint::Positive());
    a->Visit("strides", &strides, Constraint::Positive());
    a->Visit("layer_norm", &layer_norm);
    a->Visit("tanh", &tanh);
    a->Visit("random_shift_pad", &random_shift_pad, Constraint::Range(0, 64));
    a->Require(!kernels.empty() && kernels.size() == strides.size(),
               "image: kernels and strides need the same, non-zero number of entries (one per conv layer)");
  }
};

struct PointNetConfig {
  /// Widths of the shared per-point MLP (each Linear -> LayerNorm -> ReLU).
  std::vector<int> point_dims = {64, 128, 256};
  /// Feed r, g, b too (needs points recorded with colour: pointcloud.color in the task).
  bool color = false;
  bool layer_norm = false;  // after the final Linear
  bool tanh = false;
  template <class A>
  void Serialize(A* a) {
    a->Visit("point_dims", &point_dims, Constraint::Positive());
    a->Visit("color", &color);
    a->Visit("layer_norm", &layer_norm);
    a->Visit("tanh", &tanh);
    a->Require(!point_dims.empty(), "pointnet: point_dims needs at least one width");
  }
};

struct EncoderConfig {
  /// "auto" (by observation mode: state -> state, rgb -> image, pointcloud -> pointnet), "state",
  /// "image" or "pointnet".
  std::string kind = "auto";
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
    a->Visit("kind", &kind, Constraint::OneOf({"auto", "state", "image", "pointnet"}));
    a->Visit("latent_dim", &latent_dim, Constraint::Positive());
    a->Visit("cameras", &cameras);
    a->Visit("state", &state);
    a->Visit("image", &image);
    a->Visit("pointnet", &pointnet);
  }
};

/// The encoder kind `config.kind` resolves to for `obs_mode`; throws ConfigError (located at "encoder")
/// when they do not fit, e.g. kind image with obs_mode state.
std::string ResolveEncoderKind(const EncoderConfig& config, const std::string& obs_mode);

template <class T>
class Encoder {
 public:
  using Matrix = nn::Matrix<T>;
  using Vector = nn::Vector<T>;
  /// Per-thread scratch: the network's workspace and the prepared input.
  struct Workspace {
    typename nn::Sequential<T>::Workspace net;
    Matrix input;         // network input of the last Encode
    Matrix dinput;        // its adjoint in Backward
    int batch_size = -1;  // of the last Encode; -1: none yet
  };

  virtual ~Encoder() = default;
  virtual std::unique_ptr<Encoder> Clone() const = 0;
  /// "state", "image", "pointnet".
  virtual std::string kind() const = 0;

  /// Rows of z: feature_dim() + n_obs() * dims().proprio_dim ([features; proprio]).
  int latent_dim() const { return feature_dim() + proprio_rows(); }
  int feature_dim() const { return static_cast<int>(net_.out_rows()); }
  int proprio_rows() const { return n_obs_ * dims_.proprio_dim; }
  int n_obs() const { return n_obs_; }
  const ObsDims& dims() const { return dims_; }

  nn::Index num_parameters() const { return net_.num_parameters(); }
  const Vector& parameters() const { return net_.parameters(); }
  /// For optimizers; the size must not change.
  Vector* mutable_parameters() { return net_.mutable_parameters(); }
  /// Throws std::invalid_argument on a size mismatch.
  void set_parameters(const Vector& theta) { net_.set_parameters(theta); }
  /// Named tensors of the flat vector ("0.weight", ...: the network's layers, torch's naming).
  std::vector<nn::ParameterTensor> parameter_tensors() const { return net_.parameter_tensors(); }
  const nn::Sequential<T>& network() const { return net_; }

  /// z = [features; proprio] for every window of `obs` (latent_dim() x obs.batch_size). `ctx.training`
  /// enables augmentation (image) and dropout; ctx.rng must then be given.
  void Encode(const ObsBatchT<T>& obs, const nn::ForwardContext& ctx, Matrix* z, Workspace* ws) const;
  /// Backward of the last Encode with `ws`: accumulates dL/dtheta into *grad (num_parameters(), if not
  /// null) and writes the input gradients into *d_obs (if not null; see the file comment).
  void Backward(const Matrix& dL_dz, Workspace* ws, Vector* grad, ObsBatchT<T>* d_obs = nullptr) const;

 protected:
  Encoder(const ObsDims& dims, int n_obs) : dims_(dims), n_obs_(n_obs) {}
  /// Checks `obs` against dims() and writes the network input.
  virtual void PrepareInput(const ObsBatchT<T>& obs, const nn::ForwardContext& ctx, Matrix* input) const = 0;
  /// Writes the input gradients of the network part (dinput: the network's dL/dinput) into *d_obs, whose
  /// proprio already holds the pass-through part (to add to).
  virtual void InputGradient(const Matrix& dinput, int batch_size, ObsBatchT<T>* d_obs) const = 0;
  void CheckBatch(const ObsBatchT<T>& obs) const;

  ObsDims dims_;
  int n_obs_;
  nn::Sequential<T> net_;
};

template <class T>
class StateEncoder final : public Encoder<T> {
 public:
  /// Needs dims.state_dim > 0. `rng` initializes the parameters (Kaiming-uniform, core/nn).
  StateEncoder(const EncoderConfig& config, const ObsDims& dims, int n_obs, Rng* rng);
  std::unique_ptr<Encoder<T>> Clone() const override { return std::make_unique<StateEncoder>(*this); }
  std::string kind() const override { return "state"; }

 private:
  using typename Encoder<T>::Matrix;
  void PrepareInput(const ObsBatchT<T>& obs, const nn::ForwardContext& ctx, Matrix* input) const override;
  void InputGradient(const Matrix& dinput, int batch_size, ObsBatchT<T>* d_obs) const override;
};

template <class T>
class ImageEncoder final : public Encoder<T> {
 public:
  /// Needs at least one camera in dims. Throws ConfigError when the conv stack does not fit image_size.
  ImageEncoder(const EncoderConfig& config, const ObsDims& dims, int n_obs, Rng* rng);
  std::unique_ptr<Encoder<T>> Clone() const override { return std::make_unique<ImageEncoder>(*this); }
  std::string kind() const override { return "image"; }
  const ImageEncoderConfig& config() const { return config_; }

 private:
  using typename Encoder<T>::Matrix;
  void PrepareInput(const ObsBatchT<T>& obs, const nn::ForwardContext& ctx, Matrix* input) const override;
  void InputGradient(const Matrix& dinput, int batch_size, ObsBatchT<T>* d_obs) const override;
  ImageEncoderConfig config_;
};

template <class T>
class PointNetEncoder final : public Encoder<T> {
 public:
  /// Needs dims.point_rows > 0 (6 with config.pointnet.color) and num_points > 0.
  PointNetEncoder(const EncoderConfig& config, const ObsDims& dims, int n_obs, Rng* rng);
  std::unique_ptr<Encoder<T>> Clone() const override { return std::make_unique<PointNetEncoder>(*this); }
  std::string kind() const override { return "pointnet"; }

 private:
  using typename Encoder<T>::Matrix;
  void PrepareInput(const ObsBatchT<T>& obs, const nn::ForwardContext& ctx, Matrix* input) const override;
  void InputGradient(const Matrix& dinput, int batch_size, ObsBatchT<T>* d_obs) const override;
  int in_rows_;
};

/// The encoder for `obs_mode` ("state", "rgb", "pointcloud") per config.kind (see ResolveEncoderKind),
/// for windows of `n_obs` frames of `dims`, initialized from `rng`. Cameras: config.cameras must be a
/// subset of dims.cameras (ConfigError listing them otherwise); the encoder uses dims.cameras as given
/// (the dataset loads exactly config.cameras).
template <class T>
std::unique_ptr<Encoder<T>> MakeEncoder(const EncoderConfig& config, const std::string& obs_mode,
                                        const ObsDims& dims, int n_obs, Rng* rng);

extern template class Encoder<float>;
extern template class Encoder<double>;
extern template class StateEncoder<float>;
extern template class StateEncoder<double>;
extern template class ImageEncoder<float>;
extern template class ImageEncoder<double>;
extern template class PointNetEncoder<float>;
extern template class PointNetEncoder<double>;

}  // namespace difftop
