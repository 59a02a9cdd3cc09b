#include "perception/encoders/pointnet_encoder.h"

#include <stdexcept>

#include "core/errors.h"
#include "core/nn/layers.h"
#include "core/nn/max_pool_groups.h"

namespace difftop {
namespace {

using nn::Index;

/// Concatenates the features of each group of `group` consecutive columns: input R x (B g), column b g + f;
/// output (g R) x B, rows f R .. f R + R - 1 of column b = input column b g + f. In column-major storage
/// the two are the same memory, so every pass is a reshape (the layer is linear, without parameters).
template <class T>
class ConcatGroupedColumns final : public nn::Layer<T> {
 public:
  ConcatGroupedColumns(Index rows, Index group) : rows_(rows), group_(group) {}
  std::unique_ptr<nn::Layer<T>> Clone() const override {
    return std::make_unique<ConcatGroupedColumns>(*this);
  }
  std::string type_name() const override { return "ConcatGroupedColumns"; }
  Index in_rows() const override { return rows_; }
  Index out_rows() const override { return rows_ * group_; }
  Index OutputCols(Index in_cols) const override {
    if (in_cols <= 0 || in_cols % group_ != 0) {
      throw std::invalid_argument("ConcatGroupedColumns: " + std::to_string(in_cols) +
                                  " columns are not a positive multiple of the group size " +
                                  std::to_string(group_));
    }
    return in_cols / group_;
  }
  bool supports_tangent_backward() const override { return true; }

  void Forward(const T*, const nn::Matrix<T>& X, nn::Matrix<T>* Y, nn::LayerCache*,
               const nn::ForwardContext&) const override {
    *Y = Eigen::Map<const nn::Matrix<T>>(X.data(), out_rows(), X.cols() / group_);
  }
  void Backward(const T*, const nn::Matrix<T>& X, const nn::Matrix<T>&, const nn::Matrix<T>& dY,
                nn::LayerCache*, nn::Matrix<T>* dX, T*) const override {
    if (dX != nullptr) *dX = Eigen::Map<const nn::Matrix<T>>(dY.data(), rows_, X.cols());
  }
  // Xdot column c K + k is tangent k of input column c = b g + f; Ydot column b K + k, rows f R.
  void Tangent(const T*, const nn::Matrix<T>& X, const nn::Matrix<T>&, const nn::Matrix<T>& Xdot,
               nn::LayerCache*, nn::Matrix<T>* Ydot) const override {
    const Index K = Xdot.cols() / X.cols(), B = X.cols() / group_;
    Ydot->resize(out_rows(), B * K);
    for (Index b = 0; b < B; ++b) {
      for (Index f = 0; f < group_; ++f) {
        for (Index k = 0; k < K; ++k)
          Ydot->block(f * rows_, b * K + k, rows_, 1) = Xdot.col((b * group_ + f) * K + k);
      }
    }
  }
  void TangentBackward(const T*, const nn::Matrix<T>& X, const nn::Matrix<T>&, const nn::Matrix<T>&,
                       const nn::Matrix<T>&, const nn::Matrix<T>& Ybar, const nn::Matrix<T>& Ydotbar,
                       nn::LayerCache*, nn::Matrix<T>* Xbar, nn::Matrix<T>* Xdotbar, T*) const override {
    // K = 1: both passes are the reshape.
    if (Xbar != nullptr) *Xbar = Eigen::Map<const nn::Matrix<T>>(Ybar.data(), rows_, X.cols());
    if (Xdotbar != nullptr) *Xdotbar = Eigen::Map<const nn::Matrix<T>>(Ydotbar.data(), rows_, X.cols());
  }

 private:
  Index rows_, group_;
};

}  // namespace

template <class T>
std::string PointNetEncoder<T>::MissingInput(const ObsDims& dims) {
  return dims.point_rows > 0 && dims.num_points > 0 ? "" : "points (point_rows and num_points > 0)";
}

template <class T>
PointNetEncoder<T>::PointNetEncoder(const EncoderConfig& config, const ObsDims& dims, int n_obs, Rng* rng)
    : Encoder<T>(dims, n_obs), in_rows_(config.pointnet.color ? 6 : 3) {
  if (!MissingInput(dims).empty()) {
    throw ConfigError(EncoderLocation(config), "the PointNet encoder needs " + MissingInput(dims));
  }
  if (config.pointnet.color && dims.point_rows < 6) {
    throw ConfigError(
        EncoderLocation(config),
        "pointnet.color needs points with colour (6 rows), but the data has " +
            std::to_string(dims.point_rows) +
            " rows: record with pointcloud.color: true in the task, or set pointnet.color: false");
  }
  Index prev = in_rows_;
  for (int width : config.pointnet.point_dims) {
    this->net_.Add(std::make_unique<nn::Linear<T>>(prev, width), rng);
    this->net_.Add(std::make_unique<nn::LayerNorm<T>>(width), rng);
    this->net_.Add(std::make_unique<nn::ActivationLayer<T>>(nn::Activation::kReLU, width), rng);
    prev = width;
  }
  this->net_.Add(std::make_unique<nn::MaxPoolGroups<T>>(prev, dims.num_points), rng);
  this->net_.Add(std::make_unique<ConcatGroupedColumns<T>>(prev, n_obs), rng);
  this->net_.Add(std::make_unique<nn::Linear<T>>(prev * n_obs, config.latent_dim,
                                                 nn::InitSpec{nn::InitScheme::kKaimingUniform, 1.0}),
                 rng);
  this->AddLayerNormAndTanh(config.latent_dim, config.pointnet.layer_norm, config.pointnet.tanh, rng);
}

template <class T>
void PointNetEncoder<T>::PrepareInput(const ObsBatchT<T>& obs, const nn::ForwardContext&,
                                      Matrix* input) const {
  *input = obs.points.topRows(in_rows_);
}

template <class T>
void PointNetEncoder<T>::InputGradient(const Matrix& dinput, int, ObsBatchT<T>* d_obs) const {
  d_obs->points.topRows(in_rows_) = dinput;
}

template class PointNetEncoder<float>;
template class PointNetEncoder<double>;

}  // namespace difftop
