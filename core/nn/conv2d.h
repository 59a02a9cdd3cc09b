#pragma once
/// 2-D convolution over image columns (conventions: core/nn/layer.h).
///
/// Input column: one image of C x H x W values, channel-major: index (c * H + y) * W + x (the memory
/// layout of a torch (C, H, W) tensor). Output column: Cout x Ho x Wo the same way, with
/// Ho = (H + 2 padding - k) / stride + 1 (and likewise Wo); padding is zeros.
/// Parameters: "weight" (Cout, C, k, k) and "bias" (Cout), torch's layout on disk. In the flat vector the
/// weight is column-major of that shape, i.e. an Eigen Cout x (C k k) matrix whose column
/// c + C (ky + k kx) holds kernel entry (c, ky, kx).
/// Implementation: per sample and block of output rows (about 384 output pixels), im2col into a
/// (pixels) x (C k k) matrix and one Eigen GEMM with the weight, so the patches stay in L2 between the
/// two (at M = 384 rows the product runs at Eigen's full rate; stacking samples would not give the
/// output's layout). The bias is written first and the product accumulated onto it. Backward recomputes
/// the im2col blocks (no per-batch storage of patches): dW += dY_block^T cols, dX += col2im(dY_block W).
/// At stride 1 without padding there is no im2col: per sample, k^2 GEMMs (one per kernel tap) read strided
/// views of the input planes directly, over "wide" rows (every input column position of the output rows);
/// the products of the W - Wo extra positions per row are dropped (conv2d.cc).
/// Threads: the batch is split into fixed tasks of 8 samples run by ParallelFor (core/parallel.h); each task
/// has its own buffers and partial weight / bias gradients, added in task order, so every output is
/// bit-identical for any ComputeThreads().

#include "core/nn/layer.h"

namespace difftop::nn {

struct Conv2dShape {
  Index in_channels = 1;
  Index in_height = 1;
  Index in_width = 1;
  Index out_channels = 1;
  Index kernel = 3;
  Index stride = 1;
  Index padding = 0;

  Index out_height() const { return (in_height + 2 * padding - kernel) / stride + 1; }
  Index out_width() const { return (in_width + 2 * padding - kernel) / stride + 1; }
};

template <class T>
class Conv2d final : public Layer<T> {
 public:
  /// Throws std::invalid_argument if the kernel does not fit the padded input or a size is not positive.
  explicit Conv2d(const Conv2dShape& shape, InitSpec init = {});
  std::unique_ptr<Layer<T>> Clone() const override { return std::make_unique<Conv2d>(*this); }
  std::string type_name() const override { return "Conv2d"; }
  Index in_rows() const override { return s_.in_channels * s_.in_height * s_.in_width; }
  Index out_rows() const override { return s_.out_channels * s_.out_height() * s_.out_width(); }
  std::vector<ParameterTensor> parameter_tensors() const override;
  void InitializeParameters(Rng* rng, T* theta) const override;
  std::unique_ptr<LayerCache> NewCache() const override;
  bool supports_tangent_backward() const override { return true; }
  const Conv2dShape& shape() const { return s_; }
  /// Forward followed by a ReLU layer (Sequential fuses the pair): Y = conv(X) + b and Yrelu = max(Y, 0), each
  /// sample's ReLU taken while its output is in cache. The same values as Forward then the ReLU's Forward.
  void ForwardRelu(const T* theta, const Matrix<T>& X, Matrix<T>* Y, Matrix<T>* Yrelu, LayerCache* cache) const;
  /// Backward of that pair from dYrelu = dL/dYrelu: Backward at dY = dYrelu where Yrelu > 0 and 0 elsewhere
  /// (ReLU's derivative at 0 is 0), masked per sample in cache. The same values as the ReLU's Backward then
  /// Backward.
  void BackwardRelu(const T* theta, const Matrix<T>& X, const Matrix<T>& Yrelu, const Matrix<T>& dYrelu,
                    LayerCache* cache, Matrix<T>* dX, T* grad) const;

  void Forward(const T* theta, const Matrix<T>& X, Matrix<T>* Y, LayerCache* cache,
               const ForwardContext& ctx) const override;
  void Backward(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& dY,
                LayerCache* cache, Matrix<T>* dX, T* grad) const override;
  void Tangent(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& Xdot,
               LayerCache* cache, Matrix<T>* Ydot) const override;
  /// The convolution is linear in its input: Xbar = conv^T(Ybar), Xdotbar = conv^T(Ydotbar).
  void TangentBackward(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& Xdot,
                       const Matrix<T>& Ydot, const Matrix<T>& Ybar, const Matrix<T>& Ydotbar,
                       LayerCache* cache, Matrix<T>* Xbar, Matrix<T>* Xdotbar, T* grad) const override;

 private:
  // Applies the convolution (without bias when !with_bias) to every column of X; Yrelu = max(Y, 0) if not null.
  void Apply(const T* theta, const Matrix<T>& X, bool with_bias, LayerCache* cache, Matrix<T>* Y,
             Matrix<T>* Yrelu = nullptr) const;
  // For every column b: dW += dY_b^T cols(X_b), db += column sums (if db), dX_b = col2im(dY_b W) (if dX). With
  // relu_out, dY is first masked by relu_out > 0 (BackwardRelu).
  void Adjoint(const T* theta, const Matrix<T>& X, const Matrix<T>& dY, LayerCache* cache, Matrix<T>* dX,
               T* dW, T* db, const Matrix<T>* relu_out = nullptr) const;

  Conv2dShape s_;
  InitSpec init_;
};

extern template class Conv2d<float>;
extern template class Conv2d<double>;

}  // namespace difftop::nn
