#pragma once
/// ImageEncoder (kind "image"): DrQ / TD-MPC's CNN on the window's camera images.
///
/// Input: per sample, the frames of every camera are stacked on channels (channel (c n_obs + f) 3 + k =
/// colour k of frame f of camera c), each image resized with OpenCV (INTER_AREA) to image_size x
/// image_size when the camera's size differs, scaled to x / 255 - 0.5; in training only (ctx.training,
/// random_shift_pad > 0) shifted at random as in DrQ: padded by `pad` pixels replicating the border and
/// cropped back at an offset drawn uniformly from {0 .. 2 pad}^2 per sample (one offset for all frames
/// and cameras of a sample) from ctx.rng.
/// Network: conv layers (channels, kernels[i], strides[i], no padding) each followed by ReLU, flatten
/// (channel-major), Linear -> latent_dim, then optionally LayerNorm and tanh (DrQ's trunk); see
/// ImageEncoderConfig (perception/encoder_config.h).
/// Input gradients: proprio only (pass-through); images are bytes. Allocation: OpenCV's resize buffers
/// when a camera's size differs from image_size.

#include "perception/encoder.h"

namespace difftop {

template <class T>
class ImageEncoder final : public Encoder<T> {
 public:
  /// Needs at least one camera in dims. Throws ConfigError when the conv stack does not fit image_size.
  ImageEncoder(const EncoderConfig& config, const ObsDims& dims, int n_obs, Rng* rng);
  std::unique_ptr<Encoder<T>> Clone() const override { return std::make_unique<ImageEncoder>(*this); }
  EncoderKind kind() const override { return EncoderKind::kImage; }
  /// Empty if `dims` carries what the encoder reads, else what is missing (for the registry's errors).
  static std::string MissingInput(const ObsDims& dims);
  const ImageEncoderConfig& config() const { return config_; }

 private:
  using typename Encoder<T>::Matrix;
  /// Throws std::logic_error when augmentation is on without ctx.rng.
  void PrepareInput(const ObsBatchT<T>& obs, const nn::ForwardContext& ctx, Matrix* input) const override;
  void InputGradient(const Matrix& dinput, int batch_size, ObsBatchT<T>* d_obs) const override;
  ImageEncoderConfig config_;
};

/// The image input of a window, one column per sample (the layout, resizing, scaling and random shift
/// described above) from the images of `cameras` (obs.rgb[c] holds camera c), for any CNN encoder.
/// The shift is applied when ctx.training and random_shift_pad > 0; it then needs ctx.rng
/// (std::logic_error otherwise). *input is resized to 3 n_obs |cameras| image_size^2 x obs.batch_size.
template <class T>
void StackCameraImages(const ObsBatchT<T>& obs, const std::vector<CameraDims>& cameras, int n_obs,
                       int image_size, int random_shift_pad, const nn::ForwardContext& ctx,
                       nn::Matrix<T>* input);

extern template class ImageEncoder<float>;
extern template class ImageEncoder<double>;

}  // namespace difftop
