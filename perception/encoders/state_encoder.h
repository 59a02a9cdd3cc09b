#pragma once
/// StateEncoder (kind "state"): an MLP on the window's low-dimensional inputs,
/// [proprio of the n_obs frames; privileged state of the n_obs frames] (rows n_obs P + n_obs S), ->
/// feature_dim = latent_dim; hidden widths, activation and LayerNorm from StateEncoderConfig
/// (perception/encoder_config.h), initialized as nn::MakeMlp does. The upper bound every table should
/// show. Input gradients: proprio (MLP path plus pass-through) and state.

#include "perception/encoder.h"

namespace difftop {

template <class T>
class StateEncoder final : public Encoder<T> {
 public:
  /// Needs dims.state_dim > 0 (ConfigError otherwise). `rng` initializes the parameters.
  StateEncoder(const EncoderConfig& config, const ObsDims& dims, int n_obs, Rng* rng);
  std::unique_ptr<Encoder<T>> Clone() const override { return std::make_unique<StateEncoder>(*this); }
  EncoderKind kind() const override { return EncoderKind::kState; }
  /// Empty if `dims` carries what the encoder reads, else what is missing (for the registry's errors).
  static std::string MissingInput(const ObsDims& dims);

 private:
  using typename Encoder<T>::Matrix;
  void PrepareInput(const ObsBatchT<T>& obs, const nn::ForwardContext& ctx, Matrix* input) const override;
  void InputGradient(const Matrix& dinput, int batch_size, ObsBatchT<T>* d_obs) const override;
};

extern template class StateEncoder<float>;
extern template class StateEncoder<double>;

}  // namespace difftop
