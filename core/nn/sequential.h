#pragma once
/// Sequential<T>: a stack of layers with one flat parameter vector, and MakeMlp.
///
///   difftop::Rng rng(1);
///   auto net = difftop::nn::MakeMlp<float>({36, 256, 256, 32}, Activation::kELU, /*layer_norm=*/false,
///                                          Activation::kIdentity, &rng);
///   difftop::nn::Sequential<float>::Workspace ws;          // one per thread; reused across calls
///   const Eigen::MatrixXf& y = net.Forward(x, &ws);        // x: 36 x B, y: 32 x B (lives in ws)
///   Eigen::VectorXf grad = Eigen::VectorXf::Zero(net.num_parameters());
///   net.Backward(dL_dy, &ws, /*dX=*/nullptr, &grad);       // accumulates dL/dtheta
///   const Eigen::MatrixXf& jv = net.Tangent(v, &ws);       // J v, v: 36 x (K B)
///   net.TangentBackward(Eigen::MatrixXf(), u, &ws, &xbar, &vbar, &grad);  // d/d(x, v, theta) of u^T J v
///
/// Parameters: one flat vector, the layers' slices concatenated in order; parameter_tensors() names them
/// "<layer index>.<tensor>" ("0.weight", "0.bias", "2.weight", ...) as torch.nn.Sequential does.
///
/// Thread safety: the network is const in Forward / Backward / Tangent / TangentBackward; use one
/// Workspace per thread. Changing parameters (mutable_parameters) while another thread evaluates is a
/// data race.
///
/// Allocation: the first call with a Workspace allocates its buffers; later calls allocate nothing as
/// long as the shapes stay the same (batch size, and K for Tangent). A shape change resizes the affected
/// buffers, so use one workspace per call pattern (e.g. one for the solver's 60-column Jacobian passes,
/// one for K = 1 second-order passes). Eigen's GEMM packs its blocks on the stack up to
/// EIGEN_STACK_ALLOCATION_LIMIT, which difftop_core raises to 1 MiB: float layers up to 512 wide at up
/// to 256 columns are allocation-free; larger products (or double ones about half that size)
/// heap-allocate Eigen's packing buffer per product, negligible next to the product itself.

#include <memory>
#include <string>
#include <vector>

#include "core/limits.h"
#include "core/nn/layer.h"
#include "core/nn/layers.h"
#include "core/nn/packed_matrix.h"
#include "core/yaml_io.h"

namespace difftop::nn {

template <class T>
class Sequential;

/// Everything one evaluation writes: per-layer activations, tangents, adjoints and caches. Belongs to one
/// thread at a time; bound to the network it was last used with (using it with another network rebuilds
/// it, which allocates).
template <class T>
class SequentialWorkspace {
 public:
  SequentialWorkspace() = default;
  SequentialWorkspace(SequentialWorkspace&&) = default;
  SequentialWorkspace& operator=(SequentialWorkspace&&) = default;

  /// Output of layer i (i in [0, num_layers)) of the last Forward; input() is the copy of X.
  const Matrix<T>& output(Index i) const { return y_[i + 1]; }
  const Matrix<T>& input() const { return y_[0]; }

 private:
  friend class Sequential<T>;
  uint64_t network_id_ = 0;
  std::vector<std::unique_ptr<LayerCache>> caches_;
  std::vector<Matrix<T>> y_;     // y_[0] = X, y_[i + 1] = output of layer i
  std::vector<Matrix<T>> ydot_;  // tangents, same indexing
  // Adjoints, same indexing (one buffer per layer boundary, so that no buffer changes shape in a pass).
  std::vector<Matrix<T>> dy_, bar_, dotbar_;
  Index forward_cols_ = -1;  // columns of the last Forward's input; -1: none yet
  Index tangent_k_ = 0;      // K of the last Tangent; 0: none since the last Forward
  // ForwardShared: the shared rows S (y_[0] holds the own rows O), the first layer's W_S S + b, the group
  // sums of its output adjoint, and the group size (0 after any other forward).
  Matrix<T> shared_, shared_pre_, dy_sum_;
  Index group_ = 0;
};

template <class T>
class Sequential {
 public:
  using Workspace = SequentialWorkspace<T>;

  Sequential();
  Sequential(const Sequential& other);
  Sequential& operator=(const Sequential& other);
  Sequential(Sequential&&) noexcept;
  Sequential& operator=(Sequential&&) noexcept;
  ~Sequential();

  /// Appends a layer; its in_rows() must equal the current out_rows(). Its parameters are appended to
  /// the flat vector and set by its InitializeParameters when `rng` is given, else zero.
  Sequential& Add(std::unique_ptr<Layer<T>> layer, Rng* rng = nullptr);

  Index num_layers() const { return static_cast<Index>(layers_.size()); }
  const Layer<T>& layer(Index i) const { return *layers_[i]; }
  /// Rows of an input / output column (0 for an empty network).
  Index in_rows() const;
  Index out_rows() const;
  Index OutputCols(Index in_cols) const;

  Index num_parameters() const { return params_.size(); }
  const Vector<T>& parameters() const { return params_; }
  /// For optimizers and tests; the vector must keep its size (checked in Forward). Each call counts as a
  /// parameter change (parameter_version() advances, so packed weights go stale): write through the
  /// pointer right away, do not keep it across evaluations.
  Vector<T>* mutable_parameters() {
    ++parameter_version_;
    return &params_;
  }
  /// Advances on every parameter change (set_parameters, mutable_parameters, Initialize, InitializeLayer,
  /// Add); with the network's identity it tells whether a PackedWeights is current.
  uint64_t parameter_version() const { return parameter_version_; }
  /// Replaces all parameters; throws std::invalid_argument on a size mismatch.
  /// Takes any contiguous vector (a segment of a flat vector too) without a copy of its own.
  void set_parameters(const Eigen::Ref<const Vector<T>>& theta);
  /// Offset of layer i's slice in the flat vector.
  Index parameter_offset(Index i) const { return offsets_[i]; }
  /// All parameter tensors, named "<layer>.<tensor>", with absolute offsets.
  std::vector<ParameterTensor> parameter_tensors() const;

  /// Re-initializes every layer's parameters with its own InitializeParameters.
  void Initialize(Rng* rng);
  /// Re-initializes layer i's weight by `spec` (Linear / Conv2d: weight per spec, bias zero;
  /// kZero zeroes the whole slice of any layer, e.g. the last layer of a residual policy).
  void InitializeLayer(Index i, const InitSpec& spec, Rng* rng);

  /// Y = f(X). X: in_rows() x B. Returns the output (stored in ws, valid until the next Forward).
  const Matrix<T>& Forward(const Eigen::Ref<const Matrix<T>>& X, Workspace* ws,
                           const ForwardContext& ctx = {}) const;
  /// Reverse pass for dY = dL/dY (out_rows() x B of the last Forward). Writes dX = dL/dX if dX is not
  /// null, and ACCUMULATES dL/dtheta into *grad (size num_parameters()) if grad is not null.
  void Backward(const Eigen::Ref<const Matrix<T>>& dY, Workspace* ws, Matrix<T>* dX, Vector<T>* grad) const;
  /// Jacobian-vector product at the last Forward's point: Xdot has K columns per input column (column
  /// b * K + k = tangent k of sample b); returns Ydot with the same layout (valid until the next call).
  const Matrix<T>& Tangent(const Eigen::Ref<const Matrix<T>>& Xdot, Workspace* ws) const;
  /// Forward(X) and Tangent(Xdot) in one pass over the layers (Layer::ForwardTangent); the same results
  /// and workspace state as the two calls. Returns Y; Ydot is output_tangent(ws).
  const Matrix<T>& ForwardTangent(const Eigen::Ref<const Matrix<T>>& X, const Eigen::Ref<const Matrix<T>>& Xdot,
                                  Workspace* ws, const ForwardContext& ctx = {}) const;
  /// Packs the weight matrix of every Linear layer (PackedMatrix) at the current parameters, for the
  /// Forward and Tangent overloads below. Worth it when many products share one parameter version, as
  /// the solver's Jacobian passes do (16% of a forward solve went to Eigen repacking the weights).
  void Pack(PackedWeights<T>* packed) const;
  /// Whether `packed` holds this network's weights at its current parameter version.
  bool PackedCurrent(const PackedWeights<T>& packed) const {
    return packed.network_id == id_ && packed.parameter_version == parameter_version_;
  }
  /// Packs only if `packed` is not current.
  void EnsurePacked(PackedWeights<T>* packed) const {
    if (!PackedCurrent(*packed)) Pack(packed);
  }
  /// Forward on inputs whose top rows are shared by groups of `group` consecutive columns (IBC's energy on
  /// [observation features; candidate action]): column c's input is [S(:, c / group); O(:, c)], with S
  /// (s x G) and O ((in_rows() - s) x (G group)). The first layer must be Linear; it computes its product
  /// with S once per group (Linear::ForwardShared), the other layers run as in Forward. Returns the output
  /// (G group columns); equal to Forward on the stacked input up to float rounding. After it only
  /// BackwardShared may follow (Backward, Tangent and TangentBackward throw std::logic_error).
  const Matrix<T>& ForwardShared(const Eigen::Ref<const Matrix<T>>& S, const Eigen::Ref<const Matrix<T>>& O,
                                 Index group, Workspace* ws, const ForwardContext& ctx = {}) const;
  /// Backward after ForwardShared: writes dS = dL/dS (s x G: each group's columns summed) and dO = dL/dO
  /// (each if not null), and ACCUMULATES dL/dtheta into *grad (if not null).
  void BackwardShared(const Eigen::Ref<const Matrix<T>>& dY, Workspace* ws, Matrix<T>* dS, Matrix<T>* dO,
                      Vector<T>* grad) const;
  /// Forward and Tangent with the Linear products taken from `packed` (same results up to float
  /// rounding, same workspace state). Throw std::logic_error if `packed` is not current.
  const Matrix<T>& Forward(const Eigen::Ref<const Matrix<T>>& X, Workspace* ws, const PackedWeights<T>& packed,
                           const ForwardContext& ctx = {}) const;
  const Matrix<T>& Tangent(const Eigen::Ref<const Matrix<T>>& Xdot, Workspace* ws,
                           const PackedWeights<T>& packed) const;
  /// The output tangent of the last Tangent / ForwardTangent.
  static const Matrix<T>& output_tangent(const Workspace& ws) { return ws.ydot_.back(); }
  /// Reverse pass of (Forward, Tangent) after Tangent with K = 1: for S = <Ybar, Y> + <Ydotbar, Ydot>,
  /// writes Xbar = dS/dX and Xdotbar = dS/dXdot (each if not null) and accumulates dS/dtheta into *grad.
  /// An empty Ybar (0 x 0) means zero: with Ydotbar = u and Xdot = v this is the gradient of u^T J(x) v
  /// w.r.t. x, v and theta. Throws std::logic_error if a layer lacks TangentBackward.
  void TangentBackward(const Eigen::Ref<const Matrix<T>>& Ybar, const Eigen::Ref<const Matrix<T>>& Ydotbar,
                       Workspace* ws, Matrix<T>* Xbar, Matrix<T>* Xdotbar, Vector<T>* grad) const;

  /// J^T U at the last Forward's point (Backward without parameter gradients).
  void Vjp(const Eigen::Ref<const Matrix<T>>& U, Workspace* ws, Matrix<T>* JtU) const {
    Backward(U, ws, JtU, nullptr);
  }
  /// J V at the last Forward's point (Tangent).
  const Matrix<T>& Jvp(const Eigen::Ref<const Matrix<T>>& V, Workspace* ws) const { return Tangent(V, ws); }

  /// Whether every layer implements TangentBackward.
  bool supports_tangent_backward() const;
  /// One line per layer: "0: Linear 36 -> 256 (9472 parameters)".
  std::string Summary() const;

 private:
  void Prepare(Workspace* ws) const;
  const Matrix<T>& ForwardImpl(const Eigen::Ref<const Matrix<T>>& X, Workspace* ws, const ForwardContext& ctx,
                               const PackedWeights<T>* packed) const;
  const Matrix<T>& TangentImpl(const Eigen::Ref<const Matrix<T>>& Xdot, Workspace* ws,
                               const PackedWeights<T>* packed) const;
  void RequireCurrent(const PackedWeights<T>& packed, const char* method) const;
  // Throw std::logic_error / std::invalid_argument naming `method`.
  void RequireForward(const Workspace& ws, const char* method) const;
  // Throws std::logic_error naming `method` after ForwardShared (only BackwardShared may follow it).
  void RequireUnshared(const Workspace& ws, const char* method) const;
  // Forward of layers [first, num_layers()) from ws->y_[first].
  void RunLayersFrom(std::size_t first, Workspace* ws, const ForwardContext& ctx,
                     const PackedWeights<T>* packed) const;
  // Backward of layers [last, num_layers()) from ws->dy_.back(); layer 0 writes its input gradient to dX.
  void BackwardLayersTo(std::size_t last, T* g, Workspace* ws, Matrix<T>* dX) const;
  void CheckGradient(const Vector<T>* grad, const char* method) const;
  void NewId();

  std::vector<std::unique_ptr<Layer<T>>> layers_;
  std::vector<Index> offsets_;
  Vector<T> params_;
  Index num_parameters_ = 0;  // params_.size() as built by Add
  uint64_t id_ = 0;
  uint64_t parameter_version_ = 0;
};

/// A multilayer perceptron: for each hidden width, Linear -> [LayerNorm] -> activation; then a Linear to
/// the last width and the output activation. dims = {in, hidden..., out} (at least 2 entries). Weights are
/// Kaiming-uniform with the gain of the activation they feed (InitGain), biases zero.
template <class T>
Sequential<T> MakeMlp(const std::vector<int>& dims, Activation activation, bool layer_norm,
                      Activation output_activation, Rng* rng);

/// YAML form of an MLP head (hidden widths and activations; input and output widths come from the caller).
struct MlpConfig {
  std::vector<int> hidden_dims = {256, 256};
  Activation activation = Activation::kReLU;
  bool layer_norm = false;
  Activation output_activation = Activation::kIdentity;
  /// Dropout after each hidden activation (0 = none).
  double dropout = 0.0;

  template <class Archive>
  void Serialize(Archive* a) {
    a->Visit("hidden_dims", &hidden_dims, Constraint::Range(1, limits::kMaxLayerWidth));
    a->Visit("activation", &activation);
    a->Visit("layer_norm", &layer_norm);
    a->Visit("output_activation", &output_activation);
    a->Visit("dropout", &dropout, Constraint::Range(0.0, 0.95));
  }
};

/// MakeMlp from a config: in_dim -> hidden_dims -> out_dim. Throws std::invalid_argument ("MakeMlp:
/// invalid config: <field> ...") for a config that breaks its Serialize() constraints.
template <class T>
Sequential<T> MakeMlp(int in_dim, int out_dim, const MlpConfig& config, Rng* rng);

extern template class Sequential<float>;
extern template class Sequential<double>;

}  // namespace difftop::nn
