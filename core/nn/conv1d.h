#pragma once
/// 1-D (temporal) convolution and transposed convolution over sequence columns, the layers of Diffusion
/// Policy's temporal U-Net (Chi et al. 2023). Conventions: core/nn/layer.h.
///
/// Layout: one column holds a sequence of L steps of C channels, TIME-MAJOR: index l * C + c (the memory
/// layout of a torch (L, C) tensor, i.e. the transpose of torch's (C, L) Conv1d input). This is the
/// layout of an action chunk (core/dataset.h: rows k na .. k na + na - 1 = action k), so a chunk is a
/// Conv1d input as is, and a patch of k consecutive steps is k C contiguous values.
/// (Conv2d, core/nn/conv2d.h, is channel-major instead: images arrive that way.)
///
/// Conv1d:  y[o, co] = bias[co] + sum_{j < k, ci} W[co, ci, j] x[o s - p + j, ci]   (x = 0 outside [0, L))
///          Lo = (L + 2 p - k) / s + 1 (torch.nn.Conv1d with zero padding).
/// ConvTranspose1d: the adjoint of that map plus a bias (torch.nn.ConvTranspose1d, output_padding 0):
///          y[o, co] = bias[co] + sum_{l, j : l s - p + j = o} sum_ci W[ci, co, j] x[l, ci]
///          Lo = (L - 1) s - 2 p + k. With W of shape (Cin, Cout, k) shared, ConvTranspose1d(Cout -> Cin) is
///          exactly the transpose of Conv1d(Cin -> Cout) without biases (tested).
///
/// Parameters (torch names and shapes): Conv1d "weight" (Cout, Cin, k), ConvTranspose1d "weight"
/// (Cin, Cout, k); "bias" (Cout). Stored column-major of that shape, so a Conv1d weight is an Eigen
/// Cout x (Cin k) matrix whose column ci + Cin j holds tap j of input channel ci, which is exactly the
/// order of a time-major patch. Initialization: InitSpec (default Kaiming-uniform, gain sqrt 2) with
/// fan_in = Cin k for Conv1d and Cin k / s for ConvTranspose1d (each output step sees about k / s input
/// steps); biases zero.
///
/// Implementation: the whole batch at once. Conv1d gathers every patch into a (Cin k) x (B Lo) matrix
/// (contiguous copies; a plain view when k = 1, s = 1, p = 0) and does one GEMM whose result IS the output
/// (Cout x (B Lo) column-major = (Lo Cout) x B time-major). ConvTranspose1d does one GEMM of the input
/// viewed as Cin x (B L) and scatters the taps (col2im). Both are linear in x: Tangent applies the map
/// without bias, and TangentBackward (no second-order term) is provided.

#include "core/nn/layer.h"

namespace difftop::nn {

struct Conv1dShape {
  Index in_channels = 1;
  Index out_channels = 1;
  /// Input steps L.
  Index length = 1;
  Index kernel = 1;
  Index stride = 1;
  Index padding = 0;
};

template <class T>
class Conv1d final : public Layer<T> {
 public:
  /// Throws std::invalid_argument if a size is not positive, padding < 0, or the kernel does not fit the
  /// padded input.
  explicit Conv1d(const Conv1dShape& shape, InitSpec init = {});
  std::unique_ptr<Layer<T>> Clone() const override { return std::make_unique<Conv1d>(*this); }
  std::string type_name() const override { return "Conv1d"; }
  Index in_rows() const override { return s_.length * s_.in_channels; }
  Index out_rows() const override { return out_length() * s_.out_channels; }
  Index out_length() const { return (s_.length + 2 * s_.padding - s_.kernel) / s_.stride + 1; }
  std::vector<ParameterTensor> parameter_tensors() const override;
  void InitializeParameters(Rng* rng, T* theta) const override;
  std::unique_ptr<LayerCache> NewCache() const override;
  bool supports_tangent_backward() const override { return true; }
  const Conv1dShape& shape() const { return s_; }

  void Forward(const T* theta, const Matrix<T>& X, Matrix<T>* Y, LayerCache* cache,
               const ForwardContext& ctx) const override;
  void Backward(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& dY,
                LayerCache* cache, Matrix<T>* dX, T* grad) const override;
  void Tangent(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& Xdot,
               LayerCache* cache, Matrix<T>* Ydot) const override;
  void TangentBackward(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& Xdot,
                       const Matrix<T>& Ydot, const Matrix<T>& Ybar, const Matrix<T>& Ydotbar,
                       LayerCache* cache, Matrix<T>* Xbar, Matrix<T>* Xdotbar, T* grad) const override;

 private:
  // Y = conv(X) (+ bias when with_bias).
  void Apply(const T* theta, const Matrix<T>& X, bool with_bias, LayerCache* cache, Matrix<T>* Y) const;
  // dW += dY cols(X)^T and db += row sums (each if not null); dX = conv^T(dY) (if not null).
  void Adjoint(const T* theta, const Matrix<T>& X, const Matrix<T>& dY, LayerCache* cache, Matrix<T>* dX,
               T* dW, T* db) const;

  Conv1dShape s_;
  InitSpec init_;
};

template <class T>
class ConvTranspose1d final : public Layer<T> {
 public:
  /// Throws std::invalid_argument if a size is not positive, padding < 0, or the output would be empty.
  explicit ConvTranspose1d(const Conv1dShape& shape, InitSpec init = {});
  std::unique_ptr<Layer<T>> Clone() const override { return std::make_unique<ConvTranspose1d>(*this); }
  std::string type_name() const override { return "ConvTranspose1d"; }
  Index in_rows() const override { return s_.length * s_.in_channels; }
  Index out_rows() const override { return out_length() * s_.out_channels; }
  Index out_length() const { return (s_.length - 1) * s_.stride - 2 * s_.padding + s_.kernel; }
  std::vector<ParameterTensor> parameter_tensors() const override;
  void InitializeParameters(Rng* rng, T* theta) const override;
  std::unique_ptr<LayerCache> NewCache() const override;
  bool supports_tangent_backward() const override { return true; }
  const Conv1dShape& shape() const { return s_; }

  void Forward(const T* theta, const Matrix<T>& X, Matrix<T>* Y, LayerCache* cache,
               const ForwardContext& ctx) const override;
  void Backward(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& dY,
                LayerCache* cache, Matrix<T>* dX, T* grad) const override;
  void Tangent(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& Xdot,
               LayerCache* cache, Matrix<T>* Ydot) const override;
  void TangentBackward(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& Xdot,
                       const Matrix<T>& Ydot, const Matrix<T>& Ybar, const Matrix<T>& Ydotbar,
                       LayerCache* cache, Matrix<T>* Xbar, Matrix<T>* Xdotbar, T* grad) const override;

 private:
  void Apply(const T* theta, const Matrix<T>& X, bool with_bias, LayerCache* cache, Matrix<T>* Y) const;
  void Adjoint(const T* theta, const Matrix<T>& X, const Matrix<T>& dY, LayerCache* cache, Matrix<T>* dX,
               T* dW, T* db) const;

  Conv1dShape s_;
  InitSpec init_;
};

extern template class Conv1d<float>;
extern template class Conv1d<double>;
extern template class ConvTranspose1d<float>;
extern template class ConvTranspose1d<double>;

}  // namespace difftop::nn
