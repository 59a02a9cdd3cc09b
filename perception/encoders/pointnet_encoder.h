#pragma once
/// PointNetEncoder (kind "pointnet"): the DiffTOP code's PointNet on the window's point clouds.
///
/// A shared MLP on every point of every frame (Linear -> LayerNorm -> ReLU for each width of point_dims,
/// default 64, 128, 256; input x, y, z and, with color, r, g, b), max-pool over the N points of each
/// frame (nn::MaxPoolGroups; ties to the lowest index), the n_obs frame features concatenated (rows
/// f W .. f W + W - 1 = frame f), Linear -> latent_dim, optionally LayerNorm and tanh; see
/// PointNetConfig (perception/encoder_config.h). Invariant to the order of the points of a frame, not
/// to the order of the frames.
/// Input gradients: proprio (pass-through) and points (the colour rows too when used, zero otherwise).

#include "perception/encoder.h"

namespace difftop {

template <class T>
class PointNetEncoder final : public Encoder<T> {
 public:
  /// Needs dims.point_rows > 0 (6 with config.pointnet.color) and num_points > 0 (ConfigError otherwise).
  PointNetEncoder(const EncoderConfig& config, const ObsDims& dims, int n_obs, Rng* rng);
  std::unique_ptr<Encoder<T>> Clone() const override { return std::make_unique<PointNetEncoder>(*this); }
  EncoderKind kind() const override { return EncoderKind::kPointNet; }
  /// Empty if `dims` carries what the encoder reads, else what is missing (for the registry's errors).
  static std::string MissingInput(const ObsDims& dims);

 private:
  using typename Encoder<T>::Matrix;
  void PrepareInput(const ObsBatchT<T>& obs, const nn::ForwardContext& ctx, Matrix* input) const override;
  void InputGradient(const Matrix& dinput, int batch_size, ObsBatchT<T>* d_obs) const override;
  int in_rows_;
};

extern template class PointNetEncoder<float>;
extern template class PointNetEncoder<double>;

}  // namespace difftop
