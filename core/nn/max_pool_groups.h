#pragma once
/// PointNet's symmetric max-pool over the points of each sample (conventions: core/nn/layer.h).
///
/// Input: C x (B N), the N points of sample b in the consecutive columns b N .. b N + N - 1. Output: C x B,
/// Y(c, b) = max_n X(c, b N + n). The derivative routes to the arg-max; ties go to the lowest n. The
/// layer is piecewise linear, so TangentBackward has no second-order term.
/// Threads: Forward and Backward split the groups into fixed tasks (core/parallel.h) that write disjoint
/// columns; results do not depend on ComputeThreads().

#include "core/nn/layer.h"

namespace difftop::nn {

template <class T>
class MaxPoolGroups final : public Layer<T> {
 public:
  /// `channels` rows, `group_size` = N points per sample.
  MaxPoolGroups(Index channels, Index group_size);
  std::unique_ptr<Layer<T>> Clone() const override { return std::make_unique<MaxPoolGroups>(*this); }
  std::string type_name() const override { return "MaxPoolGroups"; }
  Index in_rows() const override { return channels_; }
  Index out_rows() const override { return channels_; }
  /// in_cols / N; throws std::invalid_argument unless in_cols is a positive multiple of N.
  Index OutputCols(Index in_cols) const override;
  std::unique_ptr<LayerCache> NewCache() const override;
  bool supports_tangent_backward() const override { return true; }
  Index group_size() const { return group_size_; }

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
  Index channels_, group_size_;
};

extern template class MaxPoolGroups<float>;
extern template class MaxPoolGroups<double>;

}  // namespace difftop::nn
