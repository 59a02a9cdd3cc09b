#include "core/nn/sequential.h"

#include <atomic>
#include <stdexcept>

#include "core/errors.h"
#include "core/nn/conv2d.h"
#include "core/nn/init.h"

namespace difftop::nn {
namespace {

uint64_t NextNetworkId() {
  static std::atomic<uint64_t> next{1};
  return next.fetch_add(1);
}

std::string Dims(Index rows, Index cols) { return std::to_string(rows) + " x " + std::to_string(cols); }

// Layer i when it is a Conv2d followed by a ReLU layer, else null. Forward and Backward run such a pair fused
// (Conv2d::ForwardRelu / BackwardRelu: the same values as the two layers one after the other, with one pass
// less over the activations); Tangent and TangentBackward run the layers one by one.
template <class T>
const Conv2d<T>* ConvBeforeRelu(const std::vector<std::unique_ptr<Layer<T>>>& layers, std::size_t i) {
  if (i + 1 >= layers.size()) return nullptr;
  const auto* relu = dynamic_cast<const ActivationLayer<T>*>(layers[i + 1].get());
  if (relu == nullptr || relu->kind() != Activation::kReLU) return nullptr;
  return dynamic_cast<const Conv2d<T>*>(layers[i].get());
}

}  // namespace

template <class T>
Sequential<T>::Sequential() : id_(NextNetworkId()) {}

template <class T>
Sequential<T>::Sequential(const Sequential& other)
    : offsets_(other.offsets_),
      params_(other.params_),
      num_parameters_(other.num_parameters_),
      id_(NextNetworkId()) {
  layers_.reserve(other.layers_.size());
  for (const auto& l : other.layers_) layers_.push_back(l->Clone());
}

template <class T>
Sequential<T>& Sequential<T>::operator=(const Sequential& other) {
  if (this != &other) {
    Sequential copy(other);
    *this = std::move(copy);
  }
  return *this;
}

// A moved-from network gets a fresh id, so that a workspace bound to the moved-to one never matches it.
template <class T>
Sequential<T>::Sequential(Sequential&& other) noexcept
    : layers_(std::move(other.layers_)),
      offsets_(std::move(other.offsets_)),
      params_(std::move(other.params_)),
      num_parameters_(other.num_parameters_),
      id_(other.id_),
      parameter_version_(other.parameter_version_) {
  other.layers_.clear();
  other.offsets_.clear();
  other.params_.resize(0);
  other.num_parameters_ = 0;
  other.NewId();
}

template <class T>
Sequential<T>& Sequential<T>::operator=(Sequential&& other) noexcept {
  if (this != &other) {
    layers_ = std::move(other.layers_);
    offsets_ = std::move(other.offsets_);
    params_ = std::move(other.params_);
    num_parameters_ = other.num_parameters_;
    id_ = other.id_;
    parameter_version_ = other.parameter_version_;
    other.layers_.clear();
    other.offsets_.clear();
    other.params_.resize(0);
    other.num_parameters_ = 0;
    other.NewId();
  }
  return *this;
}
template <class T>
Sequential<T>::~Sequential() = default;

template <class T>
void Sequential<T>::NewId() {
  id_ = NextNetworkId();
}

template <class T>
Sequential<T>& Sequential<T>::Add(std::unique_ptr<Layer<T>> layer, Rng* rng) {
  if (!layers_.empty() && layer->in_rows() != out_rows()) {
    throw std::invalid_argument("Sequential::Add: layer " + std::to_string(layers_.size()) + " (" +
                                layer->type_name() + ") takes " + std::to_string(layer->in_rows()) +
                                " rows, but the network outputs " + std::to_string(out_rows()));
  }
  const Index offset = params_.size();
  const Index n = layer->num_parameters();
  params_.conservativeResize(offset + n);
  num_parameters_ = offset + n;
  params_.segment(offset, n).setZero();
  if (rng != nullptr && n > 0) layer->InitializeParameters(rng, params_.data() + offset);
  offsets_.push_back(offset);
  layers_.push_back(std::move(layer));
  NewId();
  ++parameter_version_;
  return *this;
}

template <class T>
Index Sequential<T>::in_rows() const {
  return layers_.empty() ? 0 : layers_.front()->in_rows();
}

template <class T>
Index Sequential<T>::out_rows() const {
  return layers_.empty() ? 0 : layers_.back()->out_rows();
}

template <class T>
Index Sequential<T>::OutputCols(Index in_cols) const {
  for (const auto& l : layers_) in_cols = l->OutputCols(in_cols);
  return in_cols;
}

template <class T>
void Sequential<T>::set_parameters(const Eigen::Ref<const Vector<T>>& theta) {
  if (theta.size() != params_.size()) {
    throw std::invalid_argument("Sequential::set_parameters: expected " + std::to_string(params_.size()) +
                                " values, got " + std::to_string(theta.size()));
  }
  params_ = theta;
  ++parameter_version_;
}

template <class T>
std::vector<ParameterTensor> Sequential<T>::parameter_tensors() const {
  std::vector<ParameterTensor> out;
  for (std::size_t i = 0; i < layers_.size(); ++i) {
    for (ParameterTensor t : layers_[i]->parameter_tensors()) {
      t.name = std::to_string(i) + "." + t.name;
      t.offset += offsets_[i];
      out.push_back(std::move(t));
    }
  }
  return out;
}

template <class T>
void Sequential<T>::Initialize(Rng* rng) {
  ++parameter_version_;
  for (std::size_t i = 0; i < layers_.size(); ++i) {
    if (layers_[i]->num_parameters() > 0) layers_[i]->InitializeParameters(rng, params_.data() + offsets_[i]);
  }
}

template <class T>
void Sequential<T>::InitializeLayer(Index i, const InitSpec& spec, Rng* rng) {
  if (i < 0 || i >= num_layers()) {
    throw std::invalid_argument("Sequential::InitializeLayer: no layer " + std::to_string(i) +
                                " (the network has " + std::to_string(num_layers()) + ")");
  }
  ++parameter_version_;
  T* theta = params_.data() + offsets_[i];
  const Layer<T>& l = *layers_[i];
  if (spec.scheme == InitScheme::kZero) {
    std::fill(theta, theta + l.num_parameters(), T(0));
    return;
  }
  bool has_weight = false;
  for (const ParameterTensor& t : l.parameter_tensors()) {
    T* w = theta + t.offset;
    if (t.shape.size() >= 2) {
      const Index rows = static_cast<Index>(t.shape[0]);
      const Index cols = t.size() / rows;
      InitializeWeight(spec, rows, cols, cols, rng, w);
      has_weight = true;
    } else {
      std::fill(w, w + t.size(), T(0));
    }
  }
  if (!has_weight) {
    throw std::invalid_argument("Sequential::InitializeLayer: layer " + std::to_string(i) + " (" +
                                l.type_name() + ") has no weight matrix to initialize (only kZero applies)");
  }
}

template <class T>
bool Sequential<T>::supports_tangent_backward() const {
  for (const auto& l : layers_) {
    if (!l->supports_tangent_backward()) return false;
  }
  return true;
}

template <class T>
std::string Sequential<T>::Summary() const {
  std::string out;
  for (std::size_t i = 0; i < layers_.size(); ++i) {
    const Layer<T>& l = *layers_[i];
    out += std::to_string(i) + ": " + l.type_name() + " " + std::to_string(l.in_rows()) + " -> " +
           std::to_string(l.out_rows()) + " (" + std::to_string(l.num_parameters()) + " parameters)\n";
  }
  return out;
}

template <class T>
void Sequential<T>::Prepare(Workspace* ws) const {
  if (ws->network_id_ == id_) return;
  ws->network_id_ = id_;
  ws->caches_.clear();
  for (const auto& l : layers_) ws->caches_.push_back(l->NewCache());
  ws->y_.assign(layers_.size() + 1, Matrix<T>());
  ws->ydot_.assign(layers_.size() + 1, Matrix<T>());
  ws->dy_.assign(layers_.size() + 1, Matrix<T>());
  ws->bar_.assign(layers_.size() + 1, Matrix<T>());
  ws->dotbar_.assign(layers_.size() + 1, Matrix<T>());
  ws->forward_cols_ = -1;
  ws->tangent_k_ = 0;
  ws->group_ = 0;
}

template <class T>
void Sequential<T>::RequireForward(const Workspace& ws, const char* method) const {
  if (ws.network_id_ != id_ || ws.forward_cols_ < 0) {
    throw std::logic_error(std::string("Sequential::") + method + ": call Forward with this workspace first");
  }
}

template <class T>
void Sequential<T>::CheckGradient(const Vector<T>* grad, const char* method) const {
  if (grad != nullptr && grad->size() != params_.size()) {
    throw std::invalid_argument(std::string("Sequential::") + method + ": grad must have " +
                                std::to_string(params_.size()) + " entries, got " +
                                std::to_string(grad->size()));
  }
}

template <class T>
void Sequential<T>::Pack(PackedWeights<T>* packed) const {
  packed->layers.resize(layers_.size());
  for (std::size_t i = 0; i < layers_.size(); ++i) {
    if (const auto* linear = dynamic_cast<const Linear<T>*>(layers_[i].get())) {
      linear->PackWeight(params_.data() + offsets_[i], &packed->layers[i]);
    } else {
      packed->layers[i] = PackedMatrix<T>();
    }
  }
  packed->network_id = id_;
  packed->parameter_version = parameter_version_;
}

template <class T>
void Sequential<T>::RequireCurrent(const PackedWeights<T>& packed, const char* method) const {
  if (!PackedCurrent(packed)) {
    throw std::logic_error(std::string("Sequential::") + method +
                           ": the packed weights are not this network's current parameters (they changed, or "
                           "were packed from another network); call Pack or EnsurePacked first");
  }
}

template <class T>
const Matrix<T>& Sequential<T>::Forward(const Eigen::Ref<const Matrix<T>>& X, Workspace* ws,
                                        const ForwardContext& ctx) const {
  return ForwardImpl(X, ws, ctx, nullptr);
}

template <class T>
const Matrix<T>& Sequential<T>::Forward(const Eigen::Ref<const Matrix<T>>& X, Workspace* ws,
                                        const PackedWeights<T>& packed, const ForwardContext& ctx) const {
  RequireCurrent(packed, "Forward");
  return ForwardImpl(X, ws, ctx, &packed);
}

template <class T>
const Matrix<T>& Sequential<T>::ForwardImpl(const Eigen::Ref<const Matrix<T>>& X, Workspace* ws,
                                            const ForwardContext& ctx, const PackedWeights<T>* packed) const {
  if (layers_.empty()) throw std::invalid_argument("Sequential::Forward: the network has no layers");
  if (X.rows() != in_rows()) {
    throw std::invalid_argument("Sequential::Forward: expected " + std::to_string(in_rows()) +
                                " input rows, got " + Dims(X.rows(), X.cols()));
  }
  OutputCols(X.cols());  // validates column grouping (throws)
  DIFFTOP_CHECK_MSG(params_.size() == num_parameters_,
                    "the parameter vector was resized through mutable_parameters()");
  Prepare(ws);
  ws->y_[0] = X;
  RunLayersFrom(0, ws, ctx, packed);
  ws->forward_cols_ = X.cols();
  ws->tangent_k_ = 0;
  ws->group_ = 0;
  return ws->y_.back();
}

template <class T>
void Sequential<T>::RunLayersFrom(std::size_t first, Workspace* ws, const ForwardContext& ctx,
                                  const PackedWeights<T>* packed) const {
  const T* theta = params_.data();
  for (std::size_t i = first; i < layers_.size(); ++i) {
    if (const Conv2d<T>* conv = ConvBeforeRelu(layers_, i)) {
      conv->ForwardRelu(theta + offsets_[i], ws->y_[i], &ws->y_[i + 1], &ws->y_[i + 2], ws->caches_[i].get());
      ++i;  // the ReLU's output is written
      continue;
    }
    if (packed != nullptr && !packed->layers[i].empty()) {
      // Only Linear layers have panels (Pack).
      static_cast<const Linear<T>&>(*layers_[i])
          .ForwardPacked(theta + offsets_[i], packed->layers[i], ws->y_[i], &ws->y_[i + 1]);
    } else {
      layers_[i]->Forward(theta + offsets_[i], ws->y_[i], &ws->y_[i + 1], ws->caches_[i].get(), ctx);
    }
  }
}

template <class T>
const Matrix<T>& Sequential<T>::ForwardShared(const Eigen::Ref<const Matrix<T>>& S,
                                              const Eigen::Ref<const Matrix<T>>& O, Index group, Workspace* ws,
                                              const ForwardContext& ctx) const {
  const auto* first = layers_.empty() ? nullptr : dynamic_cast<const Linear<T>*>(layers_[0].get());
  if (first == nullptr) throw std::invalid_argument("Sequential::ForwardShared: the first layer must be Linear");
  if (group < 1 || S.rows() > in_rows() || O.rows() != in_rows() - S.rows() || O.cols() != S.cols() * group ||
      O.cols() == 0) {
    throw std::invalid_argument("Sequential::ForwardShared: expected S (s x G) and O ((" +
                                std::to_string(in_rows()) + " - s) x (G group)) with G, group >= 1, got S " +
                                Dims(S.rows(), S.cols()) + ", O " + Dims(O.rows(), O.cols()) + ", group " +
                                std::to_string(group));
  }
  OutputCols(O.cols());  // validates column grouping (throws)
  DIFFTOP_CHECK_MSG(params_.size() == num_parameters_,
                    "the parameter vector was resized through mutable_parameters()");
  Prepare(ws);
  ws->shared_ = S;
  ws->y_[0] = O;
  first->ForwardShared(params_.data(), ws->shared_, ws->y_[0], group, &ws->y_[1], &ws->shared_pre_);
  RunLayersFrom(1, ws, ctx, nullptr);
  ws->forward_cols_ = O.cols();
  ws->tangent_k_ = 0;
  ws->group_ = group;
  return ws->y_.back();
}

template <class T>
void Sequential<T>::Backward(const Eigen::Ref<const Matrix<T>>& dY, Workspace* ws, Matrix<T>* dX,
                             Vector<T>* grad) const {
  RequireForward(*ws, "Backward");
  const Matrix<T>& y = ws->y_.back();
  if (dY.rows() != y.rows() || dY.cols() != y.cols()) {
    throw std::invalid_argument("Sequential::Backward: dY must be " + Dims(y.rows(), y.cols()) +
                                " (the output), got " + Dims(dY.rows(), dY.cols()));
  }
  CheckGradient(grad, "Backward");
  RequireUnshared(*ws, "Backward");
  ws->dy_.back() = dY;
  BackwardLayersTo(0, grad != nullptr ? grad->data() : nullptr, ws, dX);
}

template <class T>
void Sequential<T>::BackwardLayersTo(std::size_t last, T* g, Workspace* ws, Matrix<T>* dX) const {
  const T* theta = params_.data();
  for (std::size_t i = layers_.size(); i-- > last;) {
    if (i > last) {
      if (const Conv2d<T>* conv = ConvBeforeRelu(layers_, i - 1)) {  // layer i is the ReLU after conv i - 1
        --i;
        conv->BackwardRelu(theta + offsets_[i], ws->y_[i], ws->y_[i + 2], ws->dy_[i + 2], ws->caches_[i].get(),
                           i == 0 ? dX : &ws->dy_[i], g != nullptr ? g + offsets_[i] : nullptr);
        continue;
      }
    }
    Matrix<T>* out = i == 0 ? dX : &ws->dy_[i];
    layers_[i]->Backward(theta + offsets_[i], ws->y_[i], ws->y_[i + 1], ws->dy_[i + 1], ws->caches_[i].get(),
                         out, g != nullptr ? g + offsets_[i] : nullptr);
  }
}

template <class T>
void Sequential<T>::BackwardShared(const Eigen::Ref<const Matrix<T>>& dY, Workspace* ws, Matrix<T>* dS,
                                   Matrix<T>* dO, Vector<T>* grad) const {
  RequireForward(*ws, "BackwardShared");
  if (ws->group_ == 0) {
    throw std::logic_error("Sequential::BackwardShared: call ForwardShared with this workspace first");
  }
  const Matrix<T>& y = ws->y_.back();
  if (dY.rows() != y.rows() || dY.cols() != y.cols()) {
    throw std::invalid_argument("Sequential::BackwardShared: dY must be " + Dims(y.rows(), y.cols()) +
                                " (the output), got " + Dims(dY.rows(), dY.cols()));
  }
  CheckGradient(grad, "BackwardShared");
  T* g = grad != nullptr ? grad->data() : nullptr;
  ws->dy_.back() = dY;
  BackwardLayersTo(1, g, ws, nullptr);
  static_cast<const Linear<T>&>(*layers_[0])
      .BackwardShared(params_.data(), ws->shared_, ws->y_[0], ws->group_, ws->dy_[1], dS, dO, g, &ws->dy_sum_);
}

template <class T>
void Sequential<T>::RequireUnshared(const Workspace& ws, const char* method) const {
  if (ws.group_ != 0) {
    throw std::logic_error(std::string("Sequential::") + method +
                           ": the last forward was ForwardShared; use BackwardShared, or call Forward first");
  }
}

template <class T>
const Matrix<T>& Sequential<T>::Tangent(const Eigen::Ref<const Matrix<T>>& Xdot, Workspace* ws) const {
  return TangentImpl(Xdot, ws, nullptr);
}

template <class T>
const Matrix<T>& Sequential<T>::Tangent(const Eigen::Ref<const Matrix<T>>& Xdot, Workspace* ws,
                                        const PackedWeights<T>& packed) const {
  RequireCurrent(packed, "Tangent");
  return TangentImpl(Xdot, ws, &packed);
}

template <class T>
const Matrix<T>& Sequential<T>::TangentImpl(const Eigen::Ref<const Matrix<T>>& Xdot, Workspace* ws,
                                            const PackedWeights<T>* packed) const {
  RequireForward(*ws, "Tangent");
  RequireUnshared(*ws, "Tangent");
  const Index cols = ws->forward_cols_;
  if (Xdot.rows() != in_rows() || cols == 0 || Xdot.cols() % cols != 0 || Xdot.cols() == 0) {
    throw std::invalid_argument("Sequential::Tangent: Xdot must have " + std::to_string(in_rows()) +
                                " rows and a positive multiple of " + std::to_string(cols) +
                                " columns, got " + Dims(Xdot.rows(), Xdot.cols()));
  }
  ws->ydot_[0] = Xdot;
  const T* theta = params_.data();
  for (std::size_t i = 0; i < layers_.size(); ++i) {
    if (packed != nullptr && !packed->layers[i].empty()) {
      packed->layers[i].Multiply(ws->ydot_[i], &ws->ydot_[i + 1]);  // Linear: Ydot = W Xdot
    } else {
      layers_[i]->Tangent(theta + offsets_[i], ws->y_[i], ws->y_[i + 1], ws->ydot_[i], ws->caches_[i].get(),
                          &ws->ydot_[i + 1]);
    }
  }
  ws->tangent_k_ = Xdot.cols() / cols;
  return ws->ydot_.back();
}

template <class T>
const Matrix<T>& Sequential<T>::ForwardTangent(const Eigen::Ref<const Matrix<T>>& X,
                                               const Eigen::Ref<const Matrix<T>>& Xdot, Workspace* ws,
                                               const ForwardContext& ctx) const {
  if (layers_.empty()) throw std::invalid_argument("Sequential::ForwardTangent: the network has no layers");
  if (X.rows() != in_rows() || Xdot.rows() != in_rows() || X.cols() == 0 || Xdot.cols() == 0 ||
      Xdot.cols() % X.cols() != 0) {
    throw std::invalid_argument("Sequential::ForwardTangent: X must have " + std::to_string(in_rows()) +
                                " rows and Xdot a positive multiple of X's columns, got X " +
                                Dims(X.rows(), X.cols()) + " and Xdot " + Dims(Xdot.rows(), Xdot.cols()));
  }
  OutputCols(X.cols());
  DIFFTOP_CHECK_MSG(params_.size() == num_parameters_,
                    "the parameter vector was resized through mutable_parameters()");
  Prepare(ws);
  ws->y_[0] = X;
  ws->ydot_[0] = Xdot;
  const T* theta = params_.data();
  for (std::size_t i = 0; i < layers_.size(); ++i) {
    layers_[i]->ForwardTangent(theta + offsets_[i], ws->y_[i], ws->ydot_[i], &ws->y_[i + 1], &ws->ydot_[i + 1],
                               ws->caches_[i].get(), ctx);
  }
  ws->forward_cols_ = X.cols();
  ws->tangent_k_ = Xdot.cols() / X.cols();
  ws->group_ = 0;
  return ws->y_.back();
}

template <class T>
void Sequential<T>::TangentBackward(const Eigen::Ref<const Matrix<T>>& Ybar,
                                    const Eigen::Ref<const Matrix<T>>& Ydotbar, Workspace* ws,
                                    Matrix<T>* Xbar, Matrix<T>* Xdotbar, Vector<T>* grad) const {
  for (std::size_t i = 0; i < layers_.size(); ++i) {
    if (!layers_[i]->supports_tangent_backward()) {
      throw std::logic_error("Sequential::TangentBackward: layer " + std::to_string(i) + " (" +
                             layers_[i]->type_name() + ") does not implement TangentBackward");
    }
  }
  if (ws->network_id_ != id_ || ws->tangent_k_ != 1) {
    throw std::logic_error(
        "Sequential::TangentBackward: call Forward, then Tangent with one tangent column per sample (K = 1), "
        "with this workspace first");
  }
  const Matrix<T>& y = ws->y_.back();
  const bool zero_ybar = Ybar.size() == 0;
  if ((!zero_ybar && (Ybar.rows() != y.rows() || Ybar.cols() != y.cols())) || Ydotbar.rows() != y.rows() ||
      Ydotbar.cols() != y.cols()) {
    throw std::invalid_argument("Sequential::TangentBackward: Ybar (or 0 x 0) and Ydotbar must be " +
                                Dims(y.rows(), y.cols()) + ", got " + Dims(Ybar.rows(), Ybar.cols()) +
                                " and " + Dims(Ydotbar.rows(), Ydotbar.cols()));
  }
  CheckGradient(grad, "TangentBackward");
  const T* theta = params_.data();
  T* g = grad != nullptr ? grad->data() : nullptr;
  if (zero_ybar) {
    ws->bar_.back().setZero(y.rows(), y.cols());
  } else {
    ws->bar_.back() = Ybar;
  }
  ws->dotbar_.back() = Ydotbar;
  for (std::size_t i = layers_.size(); i-- > 0;) {
    Matrix<T>* xbar = i == 0 ? Xbar : &ws->bar_[i];
    Matrix<T>* xdotbar = i == 0 ? Xdotbar : &ws->dotbar_[i];
    layers_[i]->TangentBackward(theta + offsets_[i], ws->y_[i], ws->y_[i + 1], ws->ydot_[i], ws->ydot_[i + 1],
                                ws->bar_[i + 1], ws->dotbar_[i + 1], ws->caches_[i].get(), xbar, xdotbar,
                                g != nullptr ? g + offsets_[i] : nullptr);
  }
}

namespace {

template <class T>
Sequential<T> BuildMlp(const std::vector<int>& dims, Activation activation, bool layer_norm,
                       Activation output_activation, double dropout, Rng* rng) {
  if (dims.size() < 2) throw std::invalid_argument("MakeMlp: dims needs at least {in, out}");
  for (int d : dims) {
    if (d < 1) throw std::invalid_argument("MakeMlp: every width must be positive");
  }
  Sequential<T> net;
  for (std::size_t i = 0; i + 1 < dims.size(); ++i) {
    const bool last = i + 2 == dims.size();
    const Activation act = last ? output_activation : activation;
    net.Add(std::make_unique<Linear<T>>(dims[i], dims[i + 1],
                                        InitSpec{InitScheme::kKaimingUniform, InitGain(act)}),
            rng);
    if (!last && layer_norm) net.Add(std::make_unique<LayerNorm<T>>(dims[i + 1]), rng);
    if (act != Activation::kIdentity) net.Add(std::make_unique<ActivationLayer<T>>(act, dims[i + 1]), rng);
    if (!last && dropout > 0.0) net.Add(std::make_unique<Dropout<T>>(dims[i + 1], dropout), rng);
  }
  return net;
}

}  // namespace

template <class T>
Sequential<T> MakeMlp(const std::vector<int>& dims, Activation activation, bool layer_norm,
                      Activation output_activation, Rng* rng) {
  return BuildMlp<T>(dims, activation, layer_norm, output_activation, 0.0, rng);
}

template <class T>
Sequential<T> MakeMlp(int in_dim, int out_dim, const MlpConfig& config, Rng* rng) {
  CheckValid(config, "MakeMlp");
  std::vector<int> dims = {in_dim};
  dims.insert(dims.end(), config.hidden_dims.begin(), config.hidden_dims.end());
  dims.push_back(out_dim);
  return BuildMlp<T>(dims, config.activation, config.layer_norm, config.output_activation, config.dropout, rng);
}

template class Sequential<float>;
template class Sequential<double>;
template Sequential<float> MakeMlp<float>(const std::vector<int>&, Activation, bool, Activation, Rng*);
template Sequential<double> MakeMlp<double>(const std::vector<int>&, Activation, bool, Activation, Rng*);
template Sequential<float> MakeMlp<float>(int, int, const MlpConfig&, Rng*);
template Sequential<double> MakeMlp<double>(int, int, const MlpConfig&, Rng*);

}  // namespace difftop::nn
