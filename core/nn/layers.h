#pragma once
/// Dense layers: Linear, the elementwise activations (ReLU, ELU, Mish, Tanh), LayerNorm, Dropout and
/// Identity. Conventions: core/nn/layer.h. Conv2d, MaxPoolGroups and Gru have their own headers.

#include <memory>
#include <string>

#include "core/nn/layer.h"
#include "core/nn/packed_matrix.h"
#include "core/yaml_io.h"

namespace difftop::nn {

/// Y = W X + b. Parameters: "weight" (out, in), "bias" (out). Default initialization: `init` for the
/// weight (fan_in = in), bias zero.
/// Threads (core/nn/chunked.h): Forward and the input gradient of Backward split the batch into column
/// chunks, the weight gradient splits the output rows; small products run inline. Results are
/// bit-identical for any ComputeThreads().
template <class T>
class Linear final : public Layer<T> {
 public:
  Linear(Index in, Index out, InitSpec init = {});
  std::unique_ptr<Layer<T>> Clone() const override { return std::make_unique<Linear>(*this); }
  std::string type_name() const override { return "Linear"; }
  Index in_rows() const override { return in_; }
  Index out_rows() const override { return out_; }
  std::vector<ParameterTensor> parameter_tensors() const override;
  void InitializeParameters(Rng* rng, T* theta) const override;
  bool supports_tangent_backward() const override { return true; }
  const InitSpec& init() const { return init_; }

  void Forward(const T* theta, const Matrix<T>& X, Matrix<T>* Y, LayerCache* cache,
               const ForwardContext& ctx) const override;
  void Backward(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& dY,
                LayerCache* cache, Matrix<T>* dX, T* grad) const override;
  void Tangent(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& Xdot,
               LayerCache* cache, Matrix<T>* Ydot) const override;
  void TangentBackward(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& Xdot,
                       const Matrix<T>& Ydot, const Matrix<T>& Ybar, const Matrix<T>& Ydotbar,
                       LayerCache* cache, Matrix<T>* Xbar, Matrix<T>* Xdotbar, T* grad) const override;
  /// The weight of slice `theta` packed for repeated products (Sequential::Pack), and Forward with its
  /// product taken from those panels (Tangent is then packed.Multiply(Xdot)).
  void PackWeight(const T* theta, PackedMatrix<T>* packed) const;
  void ForwardPacked(const T* theta, const PackedMatrix<T>& packed, const Matrix<T>& X, Matrix<T>* Y) const;
  /// Forward on inputs whose top rows are shared by groups of `group` columns: column c's input is
  /// [S(:, c / group); O(:, c)], S (s x G) holding the shared rows once per group, O ((in - s) x (G group))
  /// the own rows. Y = (W_S S + b) broadcast over each group + W_O O, W = [W_S W_O]: the shared product is
  /// computed once per group instead of once per column (the same maths as Forward on the stacked input,
  /// up to float rounding). `shared` is the caller's out x G buffer for W_S S + b. Throws
  /// std::invalid_argument on inconsistent shapes.
  void ForwardShared(const T* theta, const Matrix<T>& S, const Matrix<T>& O, Index group, Matrix<T>* Y,
                     Matrix<T>* shared) const;
  /// The reverse of ForwardShared for dY (out x (G group)): dS = W_S^T (dY summed over each group) if dS is
  /// not null, dO = W_O^T dY if dO is not null, and ACCUMULATES dW_S += dY_sum S^T, dW_O += dY O^T, db +=
  /// dY 1 into grad if not null. `dy_sum` is the caller's out x G buffer for the group sums of dY.
  void BackwardShared(const T* theta, const Matrix<T>& S, const Matrix<T>& O, Index group, const Matrix<T>& dY,
                      Matrix<T>* dS, Matrix<T>* dO, T* grad, Matrix<T>* dy_sum) const;

 private:
  Index in_, out_;
  InitSpec init_;
};

/// Elementwise activations.
///  - kIdentity: y = x.
///  - kReLU:  y = max(x, 0). Derivative at exactly x = 0 is taken as 0 (torch's convention); the second
///            derivative is 0 everywhere.
///  - kELU:   y = x for x > 0, exp(x) - 1 otherwise (alpha = 1). y' = 1 for x > 0, exp(x) otherwise
///            (continuous at 0); y'' = 0 for x > 0, exp(x) for x <= 0 (the jump at 0 goes to the x <= 0
///            side).
///  - kMish:  y = x tanh(softplus(x)) (Misra 2019), smooth; for x > 20, tanh(softplus(x)) = 1 to double
///            precision and is taken as 1.
///  - kTanh:  y = tanh(x), smooth.
enum class Activation { kIdentity, kReLU, kELU, kMish, kTanh };
DIFFTOP_ENUM_NAMES(Activation, {Activation::kIdentity, "identity"}, {Activation::kReLU, "relu"},
                   {Activation::kELU, "elu"}, {Activation::kMish, "mish"}, {Activation::kTanh, "tanh"})

/// EnumName(a): "identity", "relu", "elu", "mish", "tanh".
const char* ActivationName(Activation a);
/// Initialization gain for weights feeding this activation: sqrt(2) for the ReLU family (ReLU, ELU,
/// Mish), 5/3 for tanh, 1 for identity (torch.nn.init.calculate_gain; ELU and Mish use ReLU's).
double InitGain(Activation a);

template <class T>
class ActivationLayer final : public Layer<T> {
 public:
  ActivationLayer(Activation kind, Index dim);
  std::unique_ptr<Layer<T>> Clone() const override { return std::make_unique<ActivationLayer>(*this); }
  std::string type_name() const override { return ActivationName(kind_); }
  Index in_rows() const override { return dim_; }
  Index out_rows() const override { return dim_; }
  std::unique_ptr<LayerCache> NewCache() const override;
  bool supports_tangent_backward() const override { return true; }
  Activation kind() const { return kind_; }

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
  Activation kind_;
  Index dim_;
};

/// Layer normalization over the rows of each column (Ba et al. 2016):
///   y = gain * (x - mean(x)) / sqrt(var(x) + eps) + bias,  var = mean((x - mean(x))^2) (biased), eps = 1e-5.
/// Parameters: "weight" (dim) = gain, initialized to 1; "bias" (dim), initialized to 0 (torch names).
template <class T>
class LayerNorm final : public Layer<T> {
 public:
  explicit LayerNorm(Index dim, double eps = 1e-5);
  std::unique_ptr<Layer<T>> Clone() const override { return std::make_unique<LayerNorm>(*this); }
  std::string type_name() const override { return "LayerNorm"; }
  Index in_rows() const override { return dim_; }
  Index out_rows() const override { return dim_; }
  std::vector<ParameterTensor> parameter_tensors() const override;
  void InitializeParameters(Rng* rng, T* theta) const override;
  std::unique_ptr<LayerCache> NewCache() const override;
  bool supports_tangent_backward() const override { return true; }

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
  Index dim_;
  double eps_;
};

/// Inverted dropout. Training (ctx.training): each entry is kept with probability 1 - p and scaled by
/// 1 / (1 - p), with the mask drawn from ctx.rng (required); Backward and Tangent use the same mask.
/// Evaluation: identity. p in [0, 1).
template <class T>
class Dropout final : public Layer<T> {
 public:
  Dropout(Index dim, double p);
  std::unique_ptr<Layer<T>> Clone() const override { return std::make_unique<Dropout>(*this); }
  std::string type_name() const override { return "Dropout"; }
  Index in_rows() const override { return dim_; }
  Index out_rows() const override { return dim_; }
  std::unique_ptr<LayerCache> NewCache() const override;
  bool supports_tangent_backward() const override { return true; }
  double p() const { return p_; }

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
  Index dim_;
  double p_;
};

/// Y = X. Also serves as Flatten: inputs are already flat columns (e.g. a C x H x W image is one column
/// of C * H * W values, channel-major).
template <class T>
class Identity final : public Layer<T> {
 public:
  explicit Identity(Index dim) : dim_(dim) {}
  std::unique_ptr<Layer<T>> Clone() const override { return std::make_unique<Identity>(*this); }
  std::string type_name() const override { return "Identity"; }
  Index in_rows() const override { return dim_; }
  Index out_rows() const override { return dim_; }
  bool supports_tangent_backward() const override { return true; }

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
  Index dim_;
};

extern template class Linear<float>;
extern template class Linear<double>;
extern template class ActivationLayer<float>;
extern template class ActivationLayer<double>;
extern template class LayerNorm<float>;
extern template class LayerNorm<double>;
extern template class Dropout<float>;
extern template class Dropout<double>;
extern template class Identity<float>;
extern template class Identity<double>;

}  // namespace difftop::nn
