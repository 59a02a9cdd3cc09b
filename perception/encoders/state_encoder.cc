#include "perception/encoders/state_encoder.h"

#include "core/errors.h"

namespace difftop {

template <class T>
std::string StateEncoder<T>::MissingInput(const ObsDims& dims) {
  return dims.state_dim > 0 ? "" : "privileged state (state_dim > 0)";
}

template <class T>
StateEncoder<T>::StateEncoder(const EncoderConfig& config, const ObsDims& dims, int n_obs, Rng* rng)
    : Encoder<T>(dims, n_obs) {
  if (!MissingInput(dims).empty()) {
    throw ConfigError(EncoderLocation(config), "the state encoder needs " + MissingInput(dims));
  }
  nn::MlpConfig mlp;
  mlp.hidden_dims = config.state.hidden_dims;
  mlp.activation = config.state.activation;
  mlp.layer_norm = config.state.layer_norm;
  this->net_ = nn::MakeMlp<T>(n_obs * (dims.proprio_dim + dims.state_dim), config.latent_dim, mlp, rng);
}

template <class T>
void StateEncoder<T>::PrepareInput(const ObsBatchT<T>& obs, const nn::ForwardContext&, Matrix* input) const {
  const nn::Index p = obs.proprio.rows(), s = obs.state.rows();
  input->resize(p + s, obs.batch_size);
  input->topRows(p) = obs.proprio;
  input->bottomRows(s) = obs.state;
}

template <class T>
void StateEncoder<T>::InputGradient(const Matrix& dinput, int, ObsBatchT<T>* d_obs) const {
  const nn::Index p = d_obs->proprio.rows();
  d_obs->proprio += dinput.topRows(p);
  d_obs->state = dinput.bottomRows(dinput.rows() - p);
}

template class StateEncoder<float>;
template class StateEncoder<double>;

}  // namespace difftop
