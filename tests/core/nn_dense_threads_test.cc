// The layers' compute threads (core/nn/chunked.h): Linear, Gru, Adam and Ema give bit-identical results for
// 1, 2 and 3 threads at shapes large enough to be split into tasks, and the split products are right
// (directional finite differences in double at the same shapes, and the unsplit math).

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <tuple>
#include <vector>
#include <memory>

#include "core/nn/gru.h"
#include "core/nn/layers.h"
#include "core/nn/optim.h"
#include "core/nn/sequential.h"
#include "core/parallel.h"
#include "core/rng.h"

namespace difftop::nn {
namespace {

template <class T>
Matrix<T> Random(Index rows, Index cols, Rng* rng) {
  Matrix<T> m(rows, cols);
  for (Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<T>(rng->Uniform(-1.0, 1.0));
  return m;
}

// Everything one training pass of `net` produces.
struct Pass {
  Matrix<float> y, dx;
  Vector<float> grad;
};

Pass RunPass(const Sequential<float>& net, const Matrix<float>& x, const Matrix<float>& dy) {
  Pass p;
  Sequential<float>::Workspace ws;
  p.y = net.Forward(x, &ws);
  p.grad.setZero(net.num_parameters());
  net.Backward(dy, &ws, &p.dx, &p.grad);
  return p;
}

class NnDenseThreadsTest : public ::testing::Test {
 protected:
  void TearDown() override { SetComputeThreads(1); }

  // Outputs, input and parameter gradients equal (==) for 1, 2 and 3 threads.
  static void ExpectBitIdentical(const Sequential<float>& net, Index cols, uint64_t seed) {
    Rng rng(seed);
    const Matrix<float> x = Random<float>(net.in_rows(), cols, &rng);
    const Matrix<float> dy = Random<float>(net.out_rows(), net.OutputCols(cols), &rng);
    SetComputeThreads(1);
    const Pass one = RunPass(net, x, dy);
    for (int threads : {2, 3}) {
      SetComputeThreads(threads);
      const Pass many = RunPass(net, x, dy);
      EXPECT_TRUE(many.y == one.y) << threads << " threads: outputs differ";
      EXPECT_TRUE(many.dx == one.dx) << threads << " threads: input gradients differ";
      EXPECT_TRUE(many.grad == one.grad) << threads << " threads: parameter gradients differ";
    }
    SetComputeThreads(1);
  }
};

Sequential<float> LinearNet(Index in, Index out, Rng* rng) {
  Sequential<float> net;
  net.Add(std::make_unique<Linear<float>>(in, out), rng);
  return net;
}

template <class T>
Sequential<T> GruNet(Index in, Index hidden, Index seq_len, bool sequence, Rng* rng) {
  GruShape s;
  s.input_dim = in;
  s.hidden_dim = hidden;
  s.seq_len = seq_len;
  s.return_sequence = sequence;
  Sequential<T> net;
  net.Add(std::make_unique<Gru<T>>(s), rng);
  return net;
}

// 300 columns (5 column tasks), 200 output rows (5 row tasks): every product is split.
TEST_F(NnDenseThreadsTest, LinearIsBitIdenticalAcrossThreadCounts) {
  Rng rng(1);
  ExpectBitIdentical(LinearNet(96, 200, &rng), 300, 2);
  ExpectBitIdentical(LinearNet(96, 200, &rng), 129, 3);  // a last column task of one column
  ExpectBitIdentical(LinearNet(64, 7, &rng), 300, 4);    // few rows: the weight gradient runs inline
}

// Activations split the batch like Linear (Linear -> activation -> Linear, every activation).
TEST_F(NnDenseThreadsTest, ActivationsAreBitIdenticalAcrossThreadCounts) {
  for (Activation a : {Activation::kIdentity, Activation::kReLU, Activation::kELU, Activation::kMish,
                       Activation::kTanh}) {
    SCOPED_TRACE(ActivationName(a));
    Rng rng(21);
    Sequential<float> net;
    net.Add(std::make_unique<Linear<float>>(96, 200), &rng);
    net.Add(std::make_unique<ActivationLayer<float>>(a, 200), &rng);
    net.Add(std::make_unique<Linear<float>>(200, 5), &rng);
    ExpectBitIdentical(net, 300, 22);
  }
}

// IBC's energy (Sequential::ForwardShared): 12 groups of 65 columns (780 columns: 7 column tasks of 112, whose
// boundaries cut groups), a 200-wide first layer (2 row tasks for the weight gradient).
TEST_F(NnDenseThreadsTest, SharedInputForwardIsBitIdenticalAcrossThreadCounts) {
  Rng rng(41);
  const Sequential<float> net = MakeMlp<float>({76, 200, 64, 1}, Activation::kReLU, false, Activation::kIdentity,
                                               &rng);
  const Index groups = 12, group = 65;
  const Matrix<float> S = Random<float>(69, groups, &rng), O = Random<float>(7, groups * group, &rng);
  const Matrix<float> dy = Random<float>(1, groups * group, &rng);
  struct SharedPass {
    Matrix<float> y, dS, dO;
    Vector<float> grad;
  };
  auto run = [&] {
    SharedPass p;
    Sequential<float>::Workspace ws;
    p.y = net.ForwardShared(S, O, group, &ws);
    p.grad.setZero(net.num_parameters());
    net.BackwardShared(dy, &ws, &p.dS, &p.dO, &p.grad);
    return p;
  };
  SetComputeThreads(1);
  const SharedPass one = run();
  for (int threads : {2, 3}) {
    SetComputeThreads(threads);
    const SharedPass many = run();
    EXPECT_TRUE(many.y == one.y) << threads << " threads: outputs differ";
    EXPECT_TRUE(many.dS == one.dS) << threads << " threads: shared-row gradients differ";
    EXPECT_TRUE(many.dO == one.dO) << threads << " threads: own-row gradients differ";
    EXPECT_TRUE(many.grad == one.grad) << threads << " threads: parameter gradients differ";
  }
}

// The split products against the plain ones (float rounding apart).
TEST_F(NnDenseThreadsTest, SplitLinearMatchesTheUnsplitProducts) {
  Rng rng(5);
  const Sequential<float> net = LinearNet(96, 200, &rng);
  const Matrix<float> x = Random<float>(96, 300, &rng), dy = Random<float>(200, 300, &rng);
  SetComputeThreads(2);
  const Pass p = RunPass(net, x, dy);
  const Eigen::Map<const Matrix<float>> W(net.parameters().data(), 200, 96);
  const Eigen::Map<const Vector<float>> b(net.parameters().data() + 200 * 96, 200);
  const Matrix<double> Wd = W.cast<double>(), xd = x.cast<double>(), dyd = dy.cast<double>();
  const Matrix<double> y = (Wd * xd).colwise() + b.cast<double>();
  const Matrix<double> dW = dyd * xd.transpose();
  EXPECT_LT((p.y.cast<double>() - y).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_LT((p.dx.cast<double>() - Wd.transpose() * dyd).cwiseAbs().maxCoeff(), 1e-4);
  const Eigen::Map<const Matrix<float>> gW(p.grad.data(), 200, 96);
  EXPECT_LT((gW.cast<double>() - dW).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_LT((p.grad.tail(200).cast<double>() - dyd.rowwise().sum()).cwiseAbs().maxCoeff(), 1e-3);
}

// H = 100 (3 unit tasks per step), B = 48 windows of 5 steps (240 columns): the input gates, each step's
// recurrent product and the weight gradients are split.
TEST_F(NnDenseThreadsTest, GruIsBitIdenticalAcrossThreadCounts) {
  Rng rng(7);
  ExpectBitIdentical(GruNet<float>(40, 100, 5, true, &rng), 240, 8);
  ExpectBitIdentical(GruNet<float>(40, 100, 5, false, &rng), 240, 9);
}

// <R, F(x, theta)> along random directions of x and theta: central differences (double, the split
// shapes) against the gradients' directional derivatives.
TEST_F(NnDenseThreadsTest, SplitGruMatchesDirectionalFiniteDifferences) {
  SetComputeThreads(2);
  for (bool sequence : {true, false}) {
    Rng rng(11);
    Sequential<double> net = GruNet<double>(40, 100, 5, sequence, &rng);
    const Matrix<double> x = Random<double>(40, 240, &rng);
    const Matrix<double> r = Random<double>(100, net.OutputCols(240), &rng);
    const Matrix<double> dx_dir = Random<double>(40, 240, &rng);
    const Vector<double> theta = net.parameters();
    const Vector<double> dtheta = Random<double>(theta.size(), 1, &rng);
    Sequential<double>::Workspace ws;
    auto objective = [&](const Matrix<double>& at, const Vector<double>& params) {
      net.set_parameters(params);
      return (r.array() * net.Forward(at, &ws).array()).sum();
    };
    const double h = 1e-5;
    const double fd_x = (objective(x + h * dx_dir, theta) - objective(x - h * dx_dir, theta)) / (2 * h);
    const double fd_theta = (objective(x, theta + h * dtheta) - objective(x, theta - h * dtheta)) / (2 * h);
    net.set_parameters(theta);
    net.Forward(x, &ws);
    Matrix<double> dx;
    Vector<double> grad = Vector<double>::Zero(theta.size());
    net.Backward(r, &ws, &dx, &grad);
    EXPECT_NEAR((dx.array() * dx_dir.array()).sum(), fd_x, 1e-6 * std::max(1.0, std::abs(fd_x)));
    EXPECT_NEAR(grad.dot(dtheta), fd_theta, 1e-6 * std::max(1.0, std::abs(fd_theta)));
  }
}

// Adam (with clipping and both weight decays) and Ema over more than one block of the flat vector.
TEST_F(NnDenseThreadsTest, AdamAndEmaAreBitIdenticalAcrossThreadCounts) {
  for (OptimizerKind kind : {OptimizerKind::kAdam, OptimizerKind::kAdamW}) {
    AdamConfig config;
    config.kind = kind;
    config.weight_decay = 0.01;
    config.grad_clip_norm = 1.0;
    auto run = [&](int threads) {
      SetComputeThreads(threads);
      Rng rng(13);
      Vector<float> theta = Random<float>(50001, 1, &rng);
      Adam<float> adam(theta.size(), config);
      Ema<float> ema(theta, EmaConfig{});
      std::vector<double> norms;
      for (int step = 0; step < 3; ++step) {
        norms.push_back(adam.Step(Random<float>(theta.size(), 1, &rng), &theta).grad_norm);
        ema.Update(theta);
      }
      return std::make_tuple(theta, ema.weights(), norms);
    };
    const auto one = run(1);
    const auto two = run(2);
    EXPECT_TRUE(std::get<0>(one) == std::get<0>(two));
    EXPECT_TRUE(std::get<1>(one) == std::get<1>(two));
    EXPECT_EQ(std::get<2>(one), std::get<2>(two));
  }
}

}  // namespace
}  // namespace difftop::nn
