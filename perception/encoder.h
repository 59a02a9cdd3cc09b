#pragma once
/// The encoder interface: a window of observations (core/obs_batch.h) -> a latent column per sample, with
/// an explicit backward pass for end-to-end training (BC, BC-RNN, Diffusion, IBC and DiffTOP use it).
/// The encoders themselves are in perception/encoders/, their configs in perception/encoder_config.h and
/// the factory in perception/encoder_registry.h (perception/encoders.h includes all three).
///
///   std::unique_ptr<Encoder<float>> enc = MakeEncoder<float>(config, "rgb", dataset.dims(), /*n_obs=*/2, &rng);
///   Encoder<float>::Workspace ws;                               // one per thread, reused across calls
///   Eigen::MatrixXf z;
///   enc->Encode(batch.obs, {/*training=*/true, &rng}, &z, &ws);  // z: latent_dim() x B
///   Eigen::VectorXf grad = Eigen::VectorXf::Zero(enc->num_parameters());
///   enc->Backward(dL_dz, &ws, &grad);                           // accumulates dL/dtheta
///
/// Output layout: z = [features; proprio], where features (feature_dim() rows) come from the encoder's
/// network and proprio is the (normalized) proprioception of the window's n_obs frames, oldest first
/// (n_obs * proprio_dim rows, ObsBatch::proprio as is). latent_dim() = feature_dim() + n_obs * P.
///
/// Implementing an encoder (docs/adding_an_encoder.md walks through one): derive from Encoder<T>, build
/// the network into net_ in the constructor (one nn::Sequential, so one flat parameter vector named
/// like torch), and implement PrepareInput (observations -> the network's input columns, one per
/// sample) and InputGradient (the network's input gradient -> d_obs). The base class checks batches
/// against dims(), runs the network, appends proprio and does the pass-through part of Backward.
///
/// Derivatives: Backward accumulates dL/dtheta and, when d_obs is given, writes dL/d(inputs) for the
/// continuous inputs in ObsBatch layout: proprio (every encoder: the pass-through part plus whatever
/// InputGradient adds), state and points (zero where the encoder does not read them). Images are bytes:
/// no input gradient. ReLU at 0 and max-pool ties follow core/nn.
///
/// Model / workspace split and threads: an encoder is immutable in Encode / Backward (only
/// mutable_parameters() changes it); all scratch lives in the Workspace, so one encoder may serve several
/// threads with one workspace each. After the first call at a batch size an encoder allocates nothing
/// (apart from what its PrepareInput documents, e.g. OpenCV's resize buffers).
///
/// Errors: Encode throws std::invalid_argument when the batch does not match the dims the encoder was
/// built for, Backward std::logic_error when called before Encode with that workspace.

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "core/nn/layer.h"
#include "core/nn/sequential.h"
#include "core/obs_batch.h"
#include "core/rng.h"
#include "perception/encoder_config.h"

namespace difftop {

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
  virtual EncoderKind kind() const = 0;
  /// EnumName(kind()): "state", "image", "pointnet", ...
  std::string name() const { return EnumName(kind()); }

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
  void set_parameters(const Eigen::Ref<const Vector>& theta) { net_.set_parameters(theta); }
  /// Named tensors of the flat vector ("0.weight", ...: the network's layers, torch's naming).
  std::vector<nn::ParameterTensor> parameter_tensors() const { return net_.parameter_tensors(); }
  const nn::Sequential<T>& network() const { return net_; }

  /// z = [features; proprio] for every window of `obs` (latent_dim() x obs.batch_size). `ctx.training`
  /// enables augmentation and dropout; ctx.rng must then be given.
  void Encode(const ObsBatchT<T>& obs, const nn::ForwardContext& ctx, Matrix* z, Workspace* ws) const;
  /// Backward of the last Encode with `ws`: accumulates dL/dtheta into *grad (num_parameters(), if not
  /// null) and writes the input gradients into *d_obs (if not null; see the file comment).
  void Backward(const Matrix& dL_dz, Workspace* ws, Vector* grad, ObsBatchT<T>* d_obs = nullptr) const;

 protected:
  Encoder(const ObsDims& dims, int n_obs) : dims_(dims), n_obs_(n_obs) {}
  /// Writes the network input of `obs` (already checked against dims()): one column per sample.
  virtual void PrepareInput(const ObsBatchT<T>& obs, const nn::ForwardContext& ctx, Matrix* input) const = 0;
  /// Writes the input gradients of the network part (dinput: the network's dL/dinput) into *d_obs, whose
  /// proprio already holds the pass-through part (to add to) and whose state and points are zero.
  virtual void InputGradient(const Matrix& dinput, int batch_size, ObsBatchT<T>* d_obs) const = 0;
  /// Appends DrQ's trunk after the final Linear: optionally LayerNorm, then optionally tanh.
  void AddLayerNormAndTanh(nn::Index dim, bool layer_norm, bool tanh, Rng* rng);

  ObsDims dims_;
  int n_obs_;
  nn::Sequential<T> net_;

 private:
  void CheckBatch(const ObsBatchT<T>& obs) const;
};

extern template class Encoder<float>;
extern template class Encoder<double>;

}  // namespace difftop
