#pragma once
/// The layer interface of difftop's neural networks (core/nn).
///
/// Conventions (every layer, every network):
///  - Scalars: T = float for training and inference, T = double for finite-difference tests and solver
///    checks. Both are explicitly instantiated in the .cc files.
///  - Batches are column-major Eigen matrices with ONE COLUMN PER SAMPLE: X is in_rows() x B. Layers
///    that pool or recur over groups of columns (MaxPoolGroups, Gru) document how columns group.
///  - Parameters: a network owns ONE flat parameter vector; a layer sees only its slice `theta` (and the
///    matching slice `grad` of a gradient vector). A layer's slice is the concatenation of its
///    parameter_tensors() in order; each tensor's values are stored in column-major (Fortran) order of its
///    shape, so a Linear weight of shape (out, in) is an Eigen out x in matrix Map, and checkpoints
///    transpose to the row-major (numpy / torch) layout on disk.
///  - Model / workspace split: a layer is immutable configuration (const in every call). Everything a call
///    writes goes to the output matrices and to the layer's LayerCache, created once by NewCache() and
///    reused: after the first call at a given batch size nothing is allocated (buffers are resized only
///    when a shape changes). One layer may be used from several threads with one cache per thread.
///  - Derivatives: Backward is the vector-Jacobian product (and the parameter gradient), Tangent the
///    Jacobian-vector product (forward mode) at the point of the last Forward, TangentBackward the reverse
///    pass of the pair (Forward, Tangent), i.e. forward-over-reverse second-order products. At kinks
///    (ReLU at 0, max-pool ties) the derivative used is documented by each layer.
///
/// Tangent columns: Xdot may hold K tangent columns per primal column (K = Xdot.cols() / X.cols());
/// column c * K + k is tangent k of primal column c. Ydot then has K columns per output column with the
/// same ordering. Tangent k of all columns together is one direction in input space.

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/rng.h"

namespace difftop::nn {

using Index = Eigen::Index;
template <class T>
using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
template <class T>
using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;

/// Whether every entry is finite, vectorized (Eigen's allFinite() is a scalar loop; on a gradient of
/// 85k parameters it was 15% of the solver's implicit backward). x * 0 is 0 for finite x and NaN for
/// an infinity or NaN, so the sum is NaN exactly when some entry is not finite.
template <class Derived>
bool AllFinite(const Eigen::DenseBase<Derived>& m) {
  using Scalar = typename Derived::Scalar;
  return !std::isnan((m.derived().array() * Scalar(0)).sum());
}

/// Per-call settings of a forward pass.
struct ForwardContext {
  /// Training mode (Dropout drops); evaluation mode is deterministic.
  bool training = false;
  /// Source of randomness for training-mode layers (Dropout); required when training with such layers.
  Rng* rng = nullptr;
};

/// A named tensor inside a flat parameter vector.
struct ParameterTensor {
  /// "weight", "bias" inside a layer; "<layer index>.weight" inside a Sequential (torch's naming).
  std::string name;
  /// Logical shape, outermost first, as torch names it: Linear weight (out, in), Conv2d weight
  /// (out, in, k, k). Values are stored column-major (Fortran order) of this shape.
  std::vector<int64_t> shape;
  /// Index of the first value in the flat vector (relative to the layer's slice inside a layer).
  Index offset = 0;
  Index size() const;
};

/// `tensors` renamed "<prefix>.<name>" and shifted by `offset`: the tensors of one network inside the
/// flat parameter vector of a model made of several ("encoder.0.weight", "head.2.bias", ...).
std::vector<ParameterTensor> PrefixedTensors(const std::string& prefix, std::vector<ParameterTensor> tensors,
                                             Index offset);

/// "(256, 36)"
std::string ShapeString(const std::vector<int64_t>& shape);

/// Scratch state of one layer for one thread (activations' derivatives, masks, indices, buffers).
class LayerCache {
 public:
  virtual ~LayerCache() = default;
};

/// How a layer's weights are initialized by Layer::InitializeParameters.
enum class InitScheme {
  kKaimingUniform,  // U(-b, b), b = gain * sqrt(3 / fan_in) (He et al. 2015)
  kKaimingNormal,   // N(0, (gain / sqrt(fan_in))^2)
  kOrthogonal,      // gain * orthogonal matrix (Saxe et al. 2014), see core/nn/init.h
  kZero,            // all zero (e.g. the last layer of a residual policy)
};
struct InitSpec {
  InitScheme scheme = InitScheme::kKaimingUniform;
  double gain = 1.4142135623730951;  // sqrt(2), ReLU's gain
};

/// One layer. See the file comment for the conventions shared by all methods.
///
/// In every method `theta` points to the layer's parameter slice (num_parameters() values; may be null
/// when there are none) and `grad`, when not null, to the matching slice of a gradient vector, into which
/// parameter gradients are ACCUMULATED (+=). Output matrices are resized as needed. Output pointers
/// documented as optional may be null to skip that output (e.g. the input gradient of the first layer).
template <class T>
class Layer {
 public:
  virtual ~Layer() = default;
  virtual std::unique_ptr<Layer<T>> Clone() const = 0;
  /// "Linear", "ReLU", ... (for messages).
  virtual std::string type_name() const = 0;
  /// Rows of an input column / of an output column.
  virtual Index in_rows() const = 0;
  virtual Index out_rows() const = 0;
  /// Output columns for `in_cols` input columns; throws std::invalid_argument if `in_cols` is not valid
  /// for this layer (e.g. not a multiple of MaxPoolGroups' group size).
  virtual Index OutputCols(Index in_cols) const { return in_cols; }
  /// The layer's parameter tensors with offsets relative to its slice; empty for parameter-free layers.
  virtual std::vector<ParameterTensor> parameter_tensors() const { return {}; }
  Index num_parameters() const;
  /// Writes the layer's initial parameters into its slice (num_parameters() values).
  virtual void InitializeParameters(Rng* /*rng*/, T* /*theta*/) const {}
  /// A fresh cache for this layer (null if it needs none).
  virtual std::unique_ptr<LayerCache> NewCache() const { return nullptr; }
  /// Whether TangentBackward is implemented (all layers of the solver's MLPs; not Gru).
  virtual bool supports_tangent_backward() const { return false; }

  /// Y = f(X; theta).
  virtual void Forward(const T* theta, const Matrix<T>& X, Matrix<T>* Y, LayerCache* cache,
                       const ForwardContext& ctx) const = 0;
  /// Given dL/dY at the last Forward (X, Y are that call's input and output), computes dX = dL/dX
  /// (optional) and accumulates dL/dtheta into `grad` (optional).
  virtual void Backward(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& dY,
                        LayerCache* cache, Matrix<T>* dX, T* grad) const = 0;
  /// Ydot = (df/dX) Xdot at the last Forward's point, with K = Xdot.cols() / X.cols() tangent columns
  /// per primal column.
  virtual void Tangent(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& Xdot,
                       LayerCache* cache, Matrix<T>* Ydot) const = 0;
  /// Forward then Tangent in one call (same results and cache state as the two calls); a layer may
  /// override it to fuse the two. (Fusing Linear's GEMV and GEMM into one GEMM over [X | Xdot] was
  /// measured on the solver's problem and gained nothing, so no layer does today.)
  virtual void ForwardTangent(const T* theta, const Matrix<T>& X, const Matrix<T>& Xdot, Matrix<T>* Y,
                              Matrix<T>* Ydot, LayerCache* cache, const ForwardContext& ctx) const {
    Forward(theta, X, Y, cache, ctx);
    Tangent(theta, X, *Y, Xdot, cache, Ydot);
  }
  /// The reverse pass of (Forward, Tangent) with K = 1: for the scalar S = <Ybar, Y> + <Ydotbar, Ydot>
  /// (Y = f(X), Ydot = J(X) Xdot), computes Xbar = dS/dX and Xdotbar = dS/dXdot (both optional) and
  /// accumulates dS/dtheta into `grad`. Needs the second derivative of the layer. Call after Forward and
  /// Tangent with the same cache. The default throws std::logic_error (see supports_tangent_backward).
  virtual void TangentBackward(const T* theta, const Matrix<T>& X, const Matrix<T>& Y, const Matrix<T>& Xdot,
                               const Matrix<T>& Ydot, const Matrix<T>& Ybar, const Matrix<T>& Ydotbar,
                               LayerCache* cache, Matrix<T>* Xbar, Matrix<T>* Xdotbar, T* grad) const;
};

extern template class Layer<float>;
extern template class Layer<double>;

}  // namespace difftop::nn
