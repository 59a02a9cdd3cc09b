// PackedMatrix (W packed once for Eigen's GEMM kernel), Sequential's packed Forward / Tangent and their
// staleness checks, Linear's one-column TangentBackward, and AllFinite.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <functional>
#include <limits>

#include "core/nn/packed_matrix.h"
#include "core/nn/sequential.h"
#include "tests/core/nn_testing.h"

namespace difftop::nn {
namespace {

using ::testing::HasSubstr;

template <class T>
T MaxAbs(const Matrix<T>& m) {
  return m.cwiseAbs().maxCoeff();
}

TEST(PackedMatrix, EqualsEigensProductForEveryShape) {
  // Rows and depths that are and are not multiples of the kernel's panel sizes (48 x 4 for float with
  // AVX-512, 24 x 4 with AVX2), one column (the primal pass) to many.
  for (const auto& [rows, depth] : std::vector<std::pair<Index, Index>>{{256, 256}, {37, 19}, {1, 5}, {50, 57}, {3, 300}}) {
    for (Index cols : {1, 3, 4, 20, 61}) {
      SCOPED_TRACE(std::to_string(rows) + " x " + std::to_string(depth) + " times " + std::to_string(cols));
      const Matrix<float> W = Matrix<float>::Random(rows, depth), X = Matrix<float>::Random(depth, cols);
      PackedMatrix<float> packed;
      packed.Pack(W.data(), rows, depth);
      EXPECT_EQ(packed.rows(), rows);
      EXPECT_EQ(packed.cols(), depth);
      Matrix<float> Y(2, 2);  // wrong shape and garbage: Multiply assigns
      Y.setConstant(7.0f);
      packed.Multiply(X, &Y);
      const Matrix<float> expected = W * X;
      ASSERT_EQ(Y.rows(), rows);
      ASSERT_EQ(Y.cols(), cols);
      EXPECT_LE(MaxAbs<float>(Y - expected), 1e-5f * static_cast<float>(depth));
      const Matrix<double> Wd = W.cast<double>(), Xd = X.cast<double>();
      PackedMatrix<double> packed_d;
      packed_d.Pack(Wd.data(), rows, depth);
      Matrix<double> Yd;
      packed_d.Multiply(Xd, &Yd);
      EXPECT_LE(MaxAbs<double>(Yd - Wd * Xd), 1e-12 * static_cast<double>(depth));
    }
  }
}

// Blocks of a larger matrix (the GRU's gate rows and transposed columns) into a block of a larger output.
TEST(PackedMatrix, StridedBlocksAndTransposes) {
  const Matrix<float> big = Matrix<float>::Random(150, 60), X = Matrix<float>::Random(20, 7);
  const Matrix<float> Xt = Matrix<float>::Random(50, 7);
  for (const auto& [r0, rows] : std::vector<std::pair<Index, Index>>{{0, 50}, {50, 48}, {101, 49}}) {
    SCOPED_TRACE(std::to_string(r0) + " + " + std::to_string(rows));
    PackedMatrix<float> packed;
    packed.Pack(big.data() + r0, rows, 20, big.rows());  // rows r0 .. of the first 20 columns
    Matrix<float> out = Matrix<float>::Constant(rows + 9, 7, 1.0f);
    packed.MultiplyAdd(X, out.data() + 4, out.rows());
    Matrix<float> expected = Matrix<float>::Constant(rows + 9, 7, 1.0f);
    expected.middleRows(4, rows) += big.block(r0, 0, rows, 20) * X;
    EXPECT_LE(MaxAbs<float>(out - expected), 1e-4f);
    // Columns 5 .. 5 + 7 of big, rows r0 .. r0 + 50 (when they fit), transposed: 7 x 50.
    if (r0 + 50 > big.rows()) continue;
    PackedMatrix<float> transposed;
    transposed.PackTransposed(big.data() + 5 * big.rows() + r0, 50, 7, big.rows());
    EXPECT_EQ(transposed.rows(), 7);
    EXPECT_EQ(transposed.cols(), 50);
    Matrix<float> y;
    transposed.Multiply(Xt, &y);
    EXPECT_LE(MaxAbs<float>(y - big.block(r0, 5, 50, 7).transpose() * Xt), 1e-4f);
  }
  PackedMatrix<float> packed;
  packed.Pack(big.data(), 10, 20, big.rows());
  Matrix<float> out(10, 7);
  EXPECT_THAT([&] { packed.MultiplyAdd(X, out.data(), 9); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("output stride of at least 10")));
}

TEST(PackedMatrix, PackCopiesAndBadShapesAreErrors) {
  Matrix<float> W = Matrix<float>::Random(8, 6);
  const Matrix<float> X = Matrix<float>::Random(6, 2), expected = W * X;
  PackedMatrix<float> packed;
  Matrix<float> Y;
  EXPECT_THAT([&] { packed.Multiply(X, &Y); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("nothing packed")));
  packed.Pack(W.data(), 8, 6);
  W.setZero();  // the panels are a copy
  packed.Multiply(X, &Y);
  EXPECT_LE(MaxAbs<float>(Y - expected), 1e-5f);
  EXPECT_THAT([&] { packed.Multiply(Matrix<float>::Random(5, 2), &Y); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("expected X with 6 rows")));
  EXPECT_THROW(packed.Pack(W.data(), 0, 6), std::invalid_argument);
  // MultiplyAdd accumulates onto Y (what Linear's packed forward does with the bias) and needs its shape.
  Matrix<float> acc = Matrix<float>::Constant(8, 2, 0.25f);
  packed.MultiplyAdd(X, &acc);
  EXPECT_LE(MaxAbs<float>(acc - (expected.array() + 0.25f).matrix()), 1e-5f);
  Matrix<float> wrong(8, 3);
  EXPECT_THAT([&] { packed.MultiplyAdd(X, &wrong); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("Y must be 8 x 2, got 8 x 3")));
}

TEST(SequentialPacked, ForwardAndTangentEqualTheUnpackedPasses) {
  Rng rng(31);
  for (bool layer_norm : {false, true}) {
    Sequential<float> net = MakeMlp<float>({36, 256, 256, 32}, Activation::kELU, layer_norm, Activation::kTanh, &rng);
    PackedWeights<float> packed;
    net.Pack(&packed);
    EXPECT_TRUE(net.PackedCurrent(packed));
    const Matrix<float> X = Matrix<float>::Random(36, 1), Xdot = Matrix<float>::Random(36, 12);
    Sequential<float>::Workspace a, b;
    const Matrix<float> y1 = net.Forward(X, &a), yd1 = net.Tangent(Xdot, &a);
    const Matrix<float> y2 = net.Forward(X, &b, packed), yd2 = net.Tangent(Xdot, &b, packed);
    EXPECT_LE(MaxAbs<float>(y1 - y2), 1e-5f);
    EXPECT_LE(MaxAbs<float>(yd1 - yd2), 1e-4f);
    EXPECT_GT(MaxAbs<float>(yd1), 1e-2f);  // not trivially zero
    // The packed pass leaves the workspace ready for the unpacked reverse passes.
    Matrix<float> dx1, dx2;
    const Matrix<float> u = Matrix<float>::Random(32, 1);
    net.Backward(u, &a, &dx1, nullptr);
    net.Backward(u, &b, &dx2, nullptr);
    EXPECT_LE(MaxAbs<float>(dx1 - dx2), 1e-4f);
  }
}

TEST(SequentialPacked, StalePanelsAreRefusedAndEnsurePackedRepacks) {
  Rng rng(32);
  Sequential<double> net = MakeMlp<double>({4, 9, 3}, Activation::kELU, false, Activation::kIdentity, &rng);
  PackedWeights<double> packed;
  Sequential<double>::Workspace ws;
  const Matrix<double> X = Matrix<double>::Random(4, 1);
  EXPECT_THAT([&] { net.Forward(X, &ws, packed); },
              ::testing::ThrowsMessage<std::logic_error>(HasSubstr("call Pack or EnsurePacked")));
  net.Pack(&packed);
  net.Forward(X, &ws, packed);
  // Each way of changing the parameters makes the panels stale.
  const auto changes = std::vector<std::function<void()>>{
      [&] { net.set_parameters(net.parameters() * 2.0); },
      [&] { (*net.mutable_parameters())[0] += 1.0; },
      [&] { net.Initialize(&rng); },
      [&] { net.InitializeLayer(0, InitSpec{}, &rng); },
  };
  for (std::size_t i = 0; i < changes.size(); ++i) {
    SCOPED_TRACE("change " + std::to_string(i));
    net.EnsurePacked(&packed);
    ASSERT_TRUE(net.PackedCurrent(packed));
    changes[i]();
    EXPECT_FALSE(net.PackedCurrent(packed));
    EXPECT_THROW(net.Forward(X, &ws, packed), std::logic_error);
    net.EnsurePacked(&packed);
    Sequential<double>::Workspace plain;
    EXPECT_LE(MaxAbs<double>(net.Forward(X, &ws, packed) - net.Forward(X, &plain)), 1e-12);
    EXPECT_THROW(net.Tangent(Matrix<double>::Random(4, 2), &ws, PackedWeights<double>()), std::logic_error);
  }
  // Panels of another network (a copy has its own identity) are refused too.
  const Sequential<double> copy = net;
  EXPECT_FALSE(copy.PackedCurrent(packed));
  Sequential<double>::Workspace ws2;
  EXPECT_THROW(copy.Forward(X, &ws2, packed), std::logic_error);
}

TEST(LinearTangentBackward, OneColumnFusedPathEqualsTheGeneralPath) {
  // With one column and every output requested, Linear takes a fused single pass; requesting no Xdotbar
  // takes the general path. Both must accumulate the same parameter gradient and the same Xbar.
  Rng rng(33);
  const Linear<double> layer(7, 5);
  Vector<double> theta(layer.num_parameters());
  layer.InitializeParameters(&rng, theta.data());
  theta.tail(5).setRandom();  // non-zero bias
  const Matrix<double> X = Matrix<double>::Random(7, 1), Xdot = Matrix<double>::Random(7, 1);
  Matrix<double> Y, Ydot;
  layer.Forward(theta.data(), X, &Y, nullptr, {});
  layer.Tangent(theta.data(), X, Y, Xdot, nullptr, &Ydot);
  const Matrix<double> Ybar = Matrix<double>::Random(5, 1), Ydotbar = Matrix<double>::Random(5, 1);
  Vector<double> g1 = Vector<double>::Constant(theta.size(), 0.5), g2 = g1;
  Matrix<double> xb1, xdb1, xb2;
  layer.TangentBackward(theta.data(), X, Y, Xdot, Ydot, Ybar, Ydotbar, nullptr, &xb1, &xdb1, g1.data());
  layer.TangentBackward(theta.data(), X, Y, Xdot, Ydot, Ybar, Ydotbar, nullptr, &xb2, nullptr, g2.data());
  EXPECT_LE((g1 - g2).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_LE(MaxAbs<double>(xb1 - xb2), 1e-14);
  const Eigen::Map<const Matrix<double>> W(theta.data(), 5, 7);
  EXPECT_LE(MaxAbs<double>(xdb1 - W.transpose() * Ydotbar), 1e-14);
  // dS/dW = Ybar X^T + Ydotbar Xdot^T on top of the 0.5 already there.
  const Matrix<double> dW = Eigen::Map<const Matrix<double>>(g1.data(), 5, 7).array() - 0.5;
  EXPECT_LE(MaxAbs<double>(dW - Ybar * X.transpose() - Ydotbar * Xdot.transpose()), 1e-14);
}

TEST(AllFinite, FindsEveryNonFiniteEntry) {
  Vector<float> v = Vector<float>::Random(1000);
  EXPECT_TRUE(AllFinite(v));
  EXPECT_TRUE(AllFinite(Vector<float>()));
  v[3] = std::numeric_limits<float>::max();
  EXPECT_TRUE(AllFinite(v));  // large but finite: x * 0 is 0, no overflow
  for (float bad : {std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity(),
                    std::numeric_limits<float>::quiet_NaN()}) {
    for (Index i : {0, 17, 999}) {
      Vector<float> w = v;
      w[i] = bad;
      EXPECT_FALSE(AllFinite(w)) << "entry " << i << " = " << bad;
    }
  }
  Matrix<double> m = Matrix<double>::Random(5, 4);
  EXPECT_TRUE(AllFinite(m));
  m(4, 3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(AllFinite(m));
}

}  // namespace
}  // namespace difftop::nn
