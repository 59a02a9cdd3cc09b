#pragma once
/// Group normalization over sequence columns (Wu & He 2018; torch.nn.GroupNorm), the normalization of
/// Diffusion Policy's temporal U-Net. Conventions: core/nn/layer.h.
///
/// Layout: a column is L steps of C channels, time-major (index l * C + c), as for Conv1d
/// (core/nn/conv1d.h). The C channels form G groups of C / G consecutive channels; for each column and
/// group g, over the (C / G) L values x of its channels at every step:
///   y = gain[c] * (x - mean) / sqrt(var + eps) + bias[c],  var = mean((x - mean)^2) (biased), eps = 1e-5.
/// With G = 1 and L = 1 this is LayerNorm. Parameters: "weight" (C) = gain, initialized to 1; "bias" (C),
/// initialized to 0 (torch names). TangentBackward is not implemented (first-order training only).

#include "core/nn/layer.h"

namespace difftop::nn {

template <class T>
class GroupNorm final : public Layer<T> {
 public:
  /// Throws std::invalid_argument unless groups, channels and length are positive and groups divides
  /// channels.
  GroupNorm(Index groups, Index channels, Index length, double eps = 1e-5);
  std::unique_ptr<Layer<T>> Clone() const override { return std::make_unique<GroupNorm>(*this); }
  std::string type_name() const override { return "GroupNorm"; }
  Index in_rows() const override { return channels_ * length_; }
  Index out_rows() const override { return channels_ * length_; }
  std::vector<ParameterTensor> parameter_tensors() const override;
  void InitializeParameters(Rng* rng, T* theta) const override;
  std::unique_ptr<LayerCache> NewCache() const override;
  Index groups() const { return groups_; }

  void Forward(const T* theta, const Matrix<T>& X, Matrix<T>* Y, LayerCache* cache,
               const ForwardContext& ctx) const override;
  void Backward(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& dY,
                LayerCache* cache, Matrix<T>* dX, T* grad) const override;
  void Tangent(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& Xdot,
               LayerCache* cache, Matrix<T>* Ydot) const override;

 private:
  Index groups_, channels_, length_;
  double eps_;
};

extern template class GroupNorm<float>;
extern template class GroupNorm<double>;

}  // namespace difftop::nn
