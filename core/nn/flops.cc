#include "core/nn/flops.h"

#include "core/nn/conv1d.h"
#include "core/nn/conv2d.h"
#include "core/nn/group_norm.h"
#include "core/nn/gru.h"
#include "core/nn/layers.h"

namespace difftop::nn {

template <class T>
double ForwardFlops(const Layer<T>& layer, Index in_cols) {
  const double cols = static_cast<double>(in_cols);
  if (const auto* l = dynamic_cast<const Linear<T>*>(&layer)) {
    return 2.0 * static_cast<double>(l->in_rows()) * static_cast<double>(l->out_rows()) * cols;
  }
  if (const auto* c = dynamic_cast<const Conv2d<T>*>(&layer)) {
    const Conv2dShape& s = c->shape();
    const double pixels = static_cast<double>(s.out_height()) * static_cast<double>(s.out_width());
    return 2.0 * static_cast<double>(s.in_channels * s.kernel * s.kernel) * static_cast<double>(s.out_channels) *
           pixels * cols;
  }
  if (const auto* c = dynamic_cast<const Conv1d<T>*>(&layer)) {
    const Conv1dShape& s = c->shape();
    return 2.0 * static_cast<double>(s.in_channels * s.kernel) * static_cast<double>(s.out_channels) *
           static_cast<double>(c->out_length()) * cols;
  }
  if (const auto* c = dynamic_cast<const ConvTranspose1d<T>*>(&layer)) {
    const Conv1dShape& s = c->shape();
    return 2.0 * static_cast<double>(s.in_channels) * static_cast<double>(s.out_channels * s.kernel) *
           static_cast<double>(s.length) * cols;
  }
  if (const auto* g = dynamic_cast<const Gru<T>*>(&layer)) {
    const GruShape& s = g->shape();
    return 2.0 * 3.0 * static_cast<double>(s.hidden_dim) * static_cast<double>(s.input_dim + s.hidden_dim) * cols;
  }
  const double out_values = static_cast<double>(layer.out_rows()) * static_cast<double>(layer.OutputCols(in_cols));
  if (dynamic_cast<const LayerNorm<T>*>(&layer) != nullptr || dynamic_cast<const GroupNorm<T>*>(&layer) != nullptr) {
    return 5.0 * out_values;
  }
  return out_values;
}

template <class T>
double BackwardFlops(const Layer<T>& layer, Index in_cols) {
  return (layer.num_parameters() > 0 ? 2.0 : 1.0) * ForwardFlops(layer, in_cols);
}

namespace {

template <class T, class F>
double SumOverLayers(const Sequential<T>& net, Index in_cols, F per_layer) {
  double sum = 0.0;
  Index cols = in_cols;
  for (Index i = 0; i < net.num_layers(); ++i) {
    sum += per_layer(net.layer(i), cols);
    cols = net.layer(i).OutputCols(cols);
  }
  return sum;
}

}  // namespace

template <class T>
double ForwardFlops(const Sequential<T>& net, Index in_cols) {
  return SumOverLayers(net, in_cols, [](const Layer<T>& l, Index c) { return ForwardFlops(l, c); });
}

template <class T>
double BackwardFlops(const Sequential<T>& net, Index in_cols) {
  return SumOverLayers(net, in_cols, [](const Layer<T>& l, Index c) { return BackwardFlops(l, c); });
}

template <class T>
double TrainFlops(const Sequential<T>& net, Index in_cols) {
  return ForwardFlops(net, in_cols) + BackwardFlops(net, in_cols);
}

template <class T>
double SharedInputTrainFlops(const Sequential<T>& net, Index shared_rows, Index groups, Index group) {
  const double out = static_cast<double>(net.layer(0).out_rows());
  const double s = static_cast<double>(shared_rows), own = static_cast<double>(net.layer(0).in_rows()) - s;
  const double g = static_cast<double>(groups), cols = g * static_cast<double>(group);
  double sum = 2.0 * out * own * cols + 2.0 * out * s * g;  // forward
  sum += 2.0 * out * own * cols + out * cols + 4.0 * out * s * g;  // backward
  Index c = net.layer(0).OutputCols(groups * group);
  for (Index i = 1; i < net.num_layers(); ++i) {
    sum += ForwardFlops(net.layer(i), c) + BackwardFlops(net.layer(i), c);
    c = net.layer(i).OutputCols(c);
  }
  return sum;
}

#define DIFFTOP_INSTANTIATE_FLOPS(T)                             \
  template double ForwardFlops<T>(const Layer<T>&, Index);       \
  template double BackwardFlops<T>(const Layer<T>&, Index);      \
  template double ForwardFlops<T>(const Sequential<T>&, Index);  \
  template double BackwardFlops<T>(const Sequential<T>&, Index); \
  template double TrainFlops<T>(const Sequential<T>&, Index);    \
  template double SharedInputTrainFlops<T>(const Sequential<T>&, Index, Index, Index);
DIFFTOP_INSTANTIATE_FLOPS(float)
DIFFTOP_INSTANTIATE_FLOPS(double)
#undef DIFFTOP_INSTANTIATE_FLOPS

}  // namespace difftop::nn
