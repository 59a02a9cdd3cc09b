// After the first call at a given batch size, Forward / Backward / Tangent / TangentBackward must not
// allocate. Counted exactly: this test program interposes malloc (every operator new and every Eigen
// allocation goes through it) and counts calls while `g_counting` is set. Under AddressSanitizer, which
// owns malloc itself (a second definition aborts the program at start), nothing is interposed and the
// tests skip themselves.

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>

#include "core/nn/conv2d.h"
#include "core/nn/gru.h"
#include "core/nn/max_pool_groups.h"
#include "core/nn/sequential.h"
#include "core/sanitizers.h"

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_mallocs{0};
}  // namespace

#ifndef DIFFTOP_ASAN
extern "C" void* __libc_malloc(std::size_t size);  // glibc's allocator

extern "C" void* malloc(std::size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_mallocs.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(size);
}
#define DIFFTOP_SKIP_UNDER_ASAN() (void)0
#else
#define DIFFTOP_SKIP_UNDER_ASAN() \
  GTEST_SKIP() << "built with AddressSanitizer, which owns malloc: the allocation counter is not installed"
#endif

namespace difftop::nn {
namespace {

class CountMallocs {
 public:
  CountMallocs() {
    g_mallocs = 0;
    g_counting = true;
  }
  ~CountMallocs() { g_counting = false; }
  long count() const { return g_mallocs.load(); }
};

TEST(NnWorkspace, TheCounterSeesAllocations) {
  DIFFTOP_SKIP_UNDER_ASAN();
  CountMallocs c;
  Eigen::MatrixXf m(64, 64);
  auto v = std::make_unique<std::vector<int>>(100);
  EXPECT_GE(c.count(), 3);
  m.setZero();
}

// Two call patterns, each with its own workspace (alternating K in one workspace resizes its tangent
// buffers): (Forward, Backward, Tangent with K columns) and (Forward, Tangent, TangentBackward).
template <class T>
void ExpectNoAllocationAfterWarmUp(const Sequential<T>& net, Index batch, Index k, bool tangent_backward) {
  const Matrix<T> x = Matrix<T>::Random(net.in_rows(), batch);
  const Matrix<T> xdot = Matrix<T>::Random(net.in_rows(), batch * k);
  const Matrix<T> v = Matrix<T>::Random(net.in_rows(), batch);
  const Matrix<T> dy = Matrix<T>::Random(net.out_rows(), net.OutputCols(batch));
  Vector<T> grad = Vector<T>::Zero(net.num_parameters());
  Matrix<T> dx, xbar, vbar;
  typename Sequential<T>::Workspace first_order, second_order;
  auto run = [&] {
    net.Forward(x, &first_order);
    net.Backward(dy, &first_order, &dx, &grad);
    net.Tangent(xdot, &first_order);
    if (tangent_backward) {
      net.Forward(x, &second_order);
      net.Tangent(v, &second_order);
      net.TangentBackward(Matrix<T>(), dy, &second_order, &xbar, &vbar, &grad);
    }
  };
  run();  // allocates the workspaces
  const T* y_data = net.Forward(x, &first_order).data();
  run();
  CountMallocs counter;
  for (int i = 0; i < 3; ++i) run();
  EXPECT_EQ(counter.count(), 0) << "batch " << batch << ", K " << k << "\n" << net.Summary();
  EXPECT_EQ(net.Forward(x, &first_order).data(), y_data);  // buffers were reused, not reallocated
}

TEST(NnWorkspace, MlpCallsDoNotAllocateAfterWarmUp) {
  DIFFTOP_SKIP_UNDER_ASAN();
  Rng rng(1);
  const auto elu = MakeMlp<float>({36, 256, 256, 32}, Activation::kELU, false, Activation::kIdentity, &rng);
  ExpectNoAllocationAfterWarmUp(elu, 1, 60, true);  // DiffTOP's Jacobian pass
  ExpectNoAllocationAfterWarmUp(elu, 64, 1, true);
  const auto ln = MakeMlp<float>({64, 256, 256, 32}, Activation::kMish, true, Activation::kTanh, &rng);
  ExpectNoAllocationAfterWarmUp(ln, 1, 4, true);
  ExpectNoAllocationAfterWarmUp(ln, 64, 1, true);
  const auto wide = MakeMlp<float>({50, 512, 512, 1}, Activation::kELU, true, Activation::kIdentity, &rng);
  ExpectNoAllocationAfterWarmUp(wide, 256, 1, true);
}

TEST(NnWorkspace, ConvPoolAndGruDoNotAllocateAfterWarmUp) {
  DIFFTOP_SKIP_UNDER_ASAN();
  Conv2dShape s;
  s.in_channels = 3;
  s.in_height = 16;
  s.in_width = 16;
  s.out_channels = 8;
  s.kernel = 3;
  s.stride = 2;
  s.padding = 1;
  Rng rng(2);
  Sequential<float> cnn;
  cnn.Add(std::make_unique<Conv2d<float>>(s), &rng)
      .Add(std::make_unique<ActivationLayer<float>>(Activation::kReLU, cnn.out_rows()))
      .Add(std::make_unique<Linear<float>>(cnn.out_rows(), 10), &rng);
  ExpectNoAllocationAfterWarmUp(cnn, 4, 2, true);
  // Several im2col row blocks per sample (58 output rows of 8 pixels; the last block shorter) and several
  // tasks of samples (20 = 8 + 8 + 4).
  Conv2dShape tall = s;
  tall.in_channels = 2;
  tall.in_height = 60;
  tall.in_width = 10;
  tall.out_channels = 4;
  tall.stride = 1;
  tall.padding = 0;
  Sequential<float> tall_cnn;
  tall_cnn.Add(std::make_unique<Conv2d<float>>(tall), &rng)
      .Add(std::make_unique<Linear<float>>(tall_cnn.out_rows(), 3), &rng);
  ExpectNoAllocationAfterWarmUp(tall_cnn, 20, 2, true);
  Sequential<float> pointnet;
  pointnet.Add(std::make_unique<Linear<float>>(3, 64), &rng)
      .Add(std::make_unique<LayerNorm<float>>(64), &rng)
      .Add(std::make_unique<ActivationLayer<float>>(Activation::kReLU, 64))
      .Add(std::make_unique<MaxPoolGroups<float>>(64, 128));
  ExpectNoAllocationAfterWarmUp(pointnet, 2 * 128, 1, true);
  GruShape g;
  g.input_dim = 10;
  g.hidden_dim = 32;
  g.seq_len = 5;
  Sequential<float> rnn;
  rnn.Add(std::make_unique<Gru<float>>(g), &rng).Add(std::make_unique<Linear<float>>(32, 4), &rng);
  ExpectNoAllocationAfterWarmUp(rnn, 3 * 5, 2, false);
}

}  // namespace
}  // namespace difftop::nn
