#pragma once
/// A GRU over fixed-length sequences, with backward (and forward-mode tangents) through time.
/// Conventions: core/nn/layer.h.
///
/// Equations (torch.nn.GRU, gates ordered r, z, n), with h_{-1} = 0:
///   r_t = sigmoid(W_ir x_t + b_ir + W_hr h_{t-1} + b_hr)
///   z_t = sigmoid(W_iz x_t + b_iz + W_hz h_{t-1} + b_hz)
///   n_t = tanh(W_in x_t + b_in + r_t * (W_hn h_{t-1} + b_hn))
///   h_t = (1 - z_t) * n_t + z_t * h_{t-1}
/// Columns: the input is input_dim x (B L): the L steps of sample b are the consecutive columns
/// b L .. b L + L - 1. The output is every hidden state, hidden_dim x (B L) in the same layout
/// (return_sequence), or the last one, hidden_dim x B.
/// Parameters (torch names and shapes): "weight_ih" (3H, in), "weight_hh" (3H, H), "bias_ih" (3H),
/// "bias_hh" (3H); initialized U(-1/sqrt(H), 1/sqrt(H)) as torch does.
/// Threads (core/nn/chunked.h): the input gates of all steps in one product split by columns, each
/// step's recurrent product split by hidden units (rows u, H + u, 2H + u together), the weight gradients
/// of all steps in one product split by rows; bit-identical for any ComputeThreads().
/// TangentBackward is not implemented (supports_tangent_backward() is false): the solver's networks are
/// MLPs; a sequence model enters only through first-order training.

#include "core/nn/layer.h"

namespace difftop::nn {

struct GruShape {
  Index input_dim = 1;
  Index hidden_dim = 1;
  Index seq_len = 1;
  bool return_sequence = true;
};

template <class T>
class Gru final : public Layer<T> {
 public:
  explicit Gru(const GruShape& shape);
  std::unique_ptr<Layer<T>> Clone() const override { return std::make_unique<Gru>(*this); }
  std::string type_name() const override { return "Gru"; }
  Index in_rows() const override { return s_.input_dim; }
  Index out_rows() const override { return s_.hidden_dim; }
  /// Throws std::invalid_argument unless in_cols is a positive multiple of seq_len.
  Index OutputCols(Index in_cols) const override;
  std::vector<ParameterTensor> parameter_tensors() const override;
  void InitializeParameters(Rng* rng, T* theta) const override;
  std::unique_ptr<LayerCache> NewCache() const override;
  const GruShape& shape() const { return s_; }

  void Forward(const T* theta, const Matrix<T>& X, Matrix<T>* Y, LayerCache* cache,
               const ForwardContext& ctx) const override;
  void Backward(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& dY,
                LayerCache* cache, Matrix<T>* dX, T* grad) const override;
  void Tangent(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& Xdot,
               LayerCache* cache, Matrix<T>* Ydot) const override;

 private:
  // Backward through step t: the gate gradients of step t (dgi, dghn) and dh <- dh_{t-1}.
  void BackwardStep(const Eigen::Map<const Matrix<T>>& W_hh, Index t, LayerCache* cache) const;
  // dW_ih, db_ih, dW_hh, db_hh from the gate gradients of every step, one product each.
  void AccumulateWeightGradients(const Matrix<T>& X, LayerCache* cache, T* grad) const;

  GruShape s_;
};

extern template class Gru<float>;
extern template class Gru<double>;

}  // namespace difftop::nn
