#include "perception/encoders/image_encoder.h"

#include <algorithm>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "core/errors.h"
#include "core/nn/conv2d.h"
#include "core/nn/layers.h"

namespace difftop {

template <class T>
std::string ImageEncoder<T>::MissingInput(const ObsDims& dims) {
  return dims.cameras.empty() ? "at least one camera" : "";
}

template <class T>
ImageEncoder<T>::ImageEncoder(const EncoderConfig& config, const ObsDims& dims, int n_obs, Rng* rng)
    : Encoder<T>(dims, n_obs), config_(config.image) {
  if (!MissingInput(dims).empty()) {
    throw ConfigError(EncoderLocation(config), "the image encoder needs " + MissingInput(dims));
  }
  const ImageEncoderConfig& c = config_;
  if (c.kernels.empty() || c.kernels.size() != c.strides.size()) {
    throw ConfigError(EncoderLocation(config),
                      "image: kernels and strides need the same, non-zero number of entries");
  }
  nn::Index channels = 3 * n_obs * static_cast<nn::Index>(dims.cameras.size()), size = c.image_size;
  for (std::size_t i = 0; i < c.kernels.size(); ++i) {
    nn::Conv2dShape s;
    s.in_channels = channels;
    s.in_height = s.in_width = size;
    s.out_channels = c.channels;
    s.kernel = c.kernels[i];
    s.stride = c.strides[i];
    if (size < s.kernel) {
      throw ConfigError(EncoderLocation(config), "image: conv layer " + std::to_string(i) + " (kernel " +
                                                     std::to_string(s.kernel) + ") does not fit its " +
                                                     std::to_string(size) + " x " + std::to_string(size) +
                                                     " input; use a larger image_size or "
                                                     "fewer / smaller layers");
    }
    this->net_.Add(std::make_unique<nn::Conv2d<T>>(s), rng);
    channels = c.channels;
    size = s.out_height();
    this->net_.Add(std::make_unique<nn::ActivationLayer<T>>(nn::Activation::kReLU, channels * size * size),
                   rng);
  }
  this->net_.Add(std::make_unique<nn::Linear<T>>(channels * size * size, config.latent_dim,
                                                 nn::InitSpec{nn::InitScheme::kKaimingUniform, 1.0}),
                 rng);
  this->AddLayerNormAndTanh(config.latent_dim, c.layer_norm, c.tanh, rng);
}

template <class T>
void StackCameraImages(const ObsBatchT<T>& obs, const std::vector<CameraDims>& cams, int n_obs,
                       int image_size, int random_shift_pad, const nn::ForwardContext& ctx,
                       nn::Matrix<T>* input) {
  const int S = image_size, n = n_obs, pad = random_shift_pad;
  const bool shift = ctx.training && pad > 0;
  if (shift && ctx.rng == nullptr) {
    throw std::logic_error("image encoder: random-shift augmentation in training needs ForwardContext::rng");
  }
  const nn::Index plane = static_cast<nn::Index>(S) * S;
  input->resize(3 * n * static_cast<nn::Index>(cams.size()) * plane, obs.batch_size);
  cv::Mat resized;
  const T inv255 = T(1) / T(255), half = T(0.5);
  for (int b = 0; b < obs.batch_size; ++b) {
    int dx = pad, dy = pad;  // the centred crop is the identity
    if (shift) {
      dx = static_cast<int>(ctx.rng->UniformInt(2 * pad + 1));
      dy = static_cast<int>(ctx.rng->UniformInt(2 * pad + 1));
    }
    T* col = input->col(b).data();
    for (std::size_t c = 0; c < cams.size(); ++c) {
      const int h = cams[c].height, w = cams[c].width;
      for (int f = 0; f < n; ++f) {
        const uint8_t* src = obs.rgb[c].data() + (static_cast<std::size_t>(b) * n + f) * h * w * 3;
        if (h != S || w != S) {
          const cv::Mat in(h, w, CV_8UC3, const_cast<uint8_t*>(src));
          cv::resize(in, resized, cv::Size(S, S), 0, 0, cv::INTER_AREA);
          src = resized.ptr<uint8_t>();
        }
        T* dst = col + (static_cast<nn::Index>(c) * n + f) * 3 * plane;
        for (int y = 0; y < S; ++y) {
          const int sy = std::clamp(y + dy - pad, 0, S - 1);
          for (int x = 0; x < S; ++x) {
            const int sx = std::clamp(x + dx - pad, 0, S - 1);
            const uint8_t* px = src + (static_cast<std::size_t>(sy) * S + sx) * 3;
            for (int k = 0; k < 3; ++k) dst[k * plane + y * S + x] = T(px[k]) * inv255 - half;
          }
        }
      }
    }
  }
}

template <class T>
void ImageEncoder<T>::PrepareInput(const ObsBatchT<T>& obs, const nn::ForwardContext& ctx,
                                   Matrix* input) const {
  StackCameraImages(obs, this->dims_.cameras, this->n_obs_, config_.image_size, config_.random_shift_pad, ctx,
                    input);
}

template <class T>
void ImageEncoder<T>::InputGradient(const Matrix&, int, ObsBatchT<T>*) const {}

template class ImageEncoder<float>;
template class ImageEncoder<double>;
template void StackCameraImages<float>(const ObsBatchT<float>&, const std::vector<CameraDims>&, int, int, int,
                                       const nn::ForwardContext&, nn::Matrix<float>*);
template void StackCameraImages<double>(const ObsBatchT<double>&, const std::vector<CameraDims>&, int, int,
                                        int, const nn::ForwardContext&, nn::Matrix<double>*);

}  // namespace difftop
