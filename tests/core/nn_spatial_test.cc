// Finite-difference and behaviour checks of Conv2d, MaxPoolGroups and Gru.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/nn/conv2d.h"
#include "core/nn/gru.h"
#include "core/nn/max_pool_groups.h"
#include "core/nn/sequential.h"
#include "tests/core/nn_testing.h"

namespace difftop::nn {
namespace {

using testing::ExpectDerivativesMatch;
using testing::FdOptions;
using ::testing::HasSubstr;
using testing::RandomMatrix;

Conv2dShape Shape(Index c, Index h, Index w, Index cout, Index k, Index stride, Index pad) {
  Conv2dShape s;
  s.in_channels = c;
  s.in_height = h;
  s.in_width = w;
  s.out_channels = cout;
  s.kernel = k;
  s.stride = stride;
  s.padding = pad;
  return s;
}

// Direct definition of the convolution, for comparison.
double ConvAt(const Conv2dShape& s, const Eigen::VectorXd& theta, const Eigen::VectorXd& x, Index o, Index oy,
              Index ox) {
  const Index ckk = s.in_channels * s.kernel * s.kernel;
  double sum = theta(s.out_channels * ckk + o);
  for (Index c = 0; c < s.in_channels; ++c) {
    for (Index ky = 0; ky < s.kernel; ++ky) {
      for (Index kx = 0; kx < s.kernel; ++kx) {
        const Index iy = oy * s.stride - s.padding + ky, ix = ox * s.stride - s.padding + kx;
        if (iy < 0 || iy >= s.in_height || ix < 0 || ix >= s.in_width) continue;
        // Weight (o, c, ky, kx), column-major of shape (Cout, C, k, k).
        const double w = theta(o + s.out_channels * (c + s.in_channels * (ky + s.kernel * kx)));
        sum += w * x((c * s.in_height + iy) * s.in_width + ix);
      }
    }
  }
  return sum;
}

TEST(NnConv2d, MatchesTheDirectDefinition) {
  for (const Conv2dShape& s :
       {Shape(2, 5, 6, 3, 3, 2, 1), Shape(3, 4, 4, 2, 2, 1, 0), Shape(1, 7, 5, 4, 3, 3, 2),
        // Stride 1, no padding (wide rows): blocks of 384 / 27 = 14 output rows, 27 of them (14 + 13).
        Shape(2, 29, 30, 3, 3, 1, 0), Shape(3, 5, 7, 2, 3, 1, 0)}) {
    Rng rng(s.kernel * 10 + s.stride);
    Sequential<double> net;
    net.Add(std::make_unique<Conv2d<double>>(s), &rng);
    Eigen::VectorXd* p = net.mutable_parameters();
    for (Index i = 0; i < p->size(); ++i) (*p)(i) = rng.Uniform(-1, 1);
    const Eigen::MatrixXd x = RandomMatrix(net.in_rows(), 2, &rng);
    Sequential<double>::Workspace ws;
    const Eigen::MatrixXd y = net.Forward(x, &ws);
    ASSERT_EQ(y.rows(), s.out_channels * s.out_height() * s.out_width());
    for (Index b = 0; b < 2; ++b) {
      for (Index o = 0; o < s.out_channels; ++o) {
        for (Index oy = 0; oy < s.out_height(); ++oy) {
          for (Index ox = 0; ox < s.out_width(); ++ox) {
            EXPECT_NEAR(y((o * s.out_height() + oy) * s.out_width() + ox, b),
                        ConvAt(s, *p, x.col(b), o, oy, ox), 1e-12);
          }
        }
      }
    }
  }
}

TEST(NnConv2d, MatchesFiniteDifferencesWithStrideAndPadding) {
  // The last one: stride 1, no padding, in wide-row blocks of 6, 6 and 1 output rows (Wo = 59).
  for (const Conv2dShape& s : {Shape(2, 5, 6, 3, 3, 2, 1), Shape(3, 4, 4, 2, 2, 1, 0), Shape(1, 14, 60, 2, 2, 1, 0)}) {
    Rng rng(61);
    Sequential<double> net;
    net.Add(std::make_unique<Conv2d<double>>(s));
    ExpectDerivativesMatch(&net, RandomMatrix(net.in_rows(), 2, &rng), 61);
    FdOptions multi;
    multi.k = 2;
    ExpectDerivativesMatch(&net, RandomMatrix(net.in_rows(), 2, &rng), 62, 1e-6, multi);
  }
}

TEST(NnConv2d, StackedWithActivationAndLinear) {
  Rng rng(63);
  const Conv2dShape s1 = Shape(2, 6, 6, 3, 3, 2, 1);
  const Conv2dShape s2 = Shape(3, s1.out_height(), s1.out_width(), 2, 2, 1, 0);
  Sequential<double> net;
  net.Add(std::make_unique<Conv2d<double>>(s1))
      .Add(std::make_unique<ActivationLayer<double>>(Activation::kELU, 3 * 9))
      .Add(std::make_unique<Conv2d<double>>(s2))
      .Add(std::make_unique<Linear<double>>(2 * 4, 3));
  ExpectDerivativesMatch(&net, RandomMatrix(net.in_rows(), 2, &rng), 63);
}

// Sequential runs Conv2d + ReLU fused (Conv2d::ForwardRelu / BackwardRelu): the same values as the layers run one
// by one (bit for bit but for the bias gradients' rounding), for the stride-2 im2col path and the stride-1
// wide-row path, with ReLU outputs at 0.
TEST(NnConv2d, FusedReluEqualsTheLayersOneByOne) {
  Rng rng(64);
  const Conv2dShape s1 = Shape(3, 17, 17, 4, 3, 2, 1), s2 = Shape(4, 9, 9, 5, 3, 1, 0);
  Sequential<float> net;
  net.Add(std::make_unique<Conv2d<float>>(s1), &rng)
      .Add(std::make_unique<ActivationLayer<float>>(Activation::kReLU, 4 * 81))
      .Add(std::make_unique<Conv2d<float>>(s2), &rng)
      .Add(std::make_unique<ActivationLayer<float>>(Activation::kReLU, 5 * 49))
      .Add(std::make_unique<Linear<float>>(5 * 49, 3), &rng);
  const Matrix<float> x = RandomMatrix(net.in_rows(), 3, &rng).cast<float>();
  const Matrix<float> dy = RandomMatrix(3, 3, &rng).cast<float>();
  Sequential<float>::Workspace ws;
  const Matrix<float> y = net.Forward(x, &ws);
  Matrix<float> dx;
  Vector<float> grad = Vector<float>::Zero(net.num_parameters());
  net.Backward(dy, &ws, &dx, &grad);
  // The same layers by hand.
  std::vector<Matrix<float>> a(6), d(6);
  std::vector<std::unique_ptr<LayerCache>> caches;
  a[0] = x;
  for (Index i = 0; i < 5; ++i) {
    caches.push_back(net.layer(i).NewCache());
    net.layer(i).Forward(net.parameters().data() + net.parameter_offset(i), a[i], &a[i + 1], caches[i].get(), {});
  }
  EXPECT_TRUE(a[5] == y);
  EXPECT_TRUE(ws.output(1) == a[2]);  // the ReLU outputs the fused pass wrote
  EXPECT_TRUE(ws.output(0) == a[1]);  // and the convolution's
  EXPECT_GT((a[2].array() == 0.0f).count(), 10);
  Vector<float> g = Vector<float>::Zero(net.num_parameters());
  d[5] = dy;
  for (Index i = 5; i-- > 0;) {
    net.layer(i).Backward(net.parameters().data() + net.parameter_offset(i), a[i], a[i + 1], d[i + 1],
                          caches[i].get(), &d[i], g.data() + net.parameter_offset(i));
  }
  EXPECT_TRUE(d[0] == dx);
  // The bias gradient sums the masked adjoint from the fused pass's own buffer: Eigen's reduction order
  // follows the buffer's alignment, so it may differ in the last bit.
  EXPECT_LE((g - grad).cwiseAbs().maxCoeff(), 1e-6f * g.cwiseAbs().maxCoeff());
  EXPECT_TRUE(g.head(108) == grad.head(108));  // the first convolution's weight gradient
  EXPECT_GT(dx.cwiseAbs().maxCoeff(), 0.0f);
}

TEST(NnConv2d, RejectsAKernelLargerThanTheInput) {
  try {
    Conv2d<float> c(Shape(1, 2, 2, 1, 5, 1, 1));
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("kernel 5 does not fit the padded input 4 x 4"));
  }
}

TEST(NnMaxPoolGroups, PoolsEachSampleAndMatchesFiniteDifferences) {
  Rng rng(71);
  Sequential<double> net;
  net.Add(std::make_unique<Linear<double>>(3, 4)).Add(std::make_unique<MaxPoolGroups<double>>(4, 5));
  const Eigen::MatrixXd x = RandomMatrix(3, 2 * 5, &rng);
  ExpectDerivativesMatch(&net, x, 71);
  FdOptions multi;
  multi.k = 3;
  ExpectDerivativesMatch(&net, x, 72, 1e-6, multi);
  Sequential<double>::Workspace ws;
  const Eigen::MatrixXd y = net.Forward(x, &ws);
  ASSERT_EQ(y.cols(), 2);
  for (Index b = 0; b < 2; ++b) {
    EXPECT_EQ(y.col(b), ws.output(0).middleCols(b * 5, 5).rowwise().maxCoeff());
  }
}

TEST(NnMaxPoolGroups, TiesGoToTheLowestIndex) {
  Sequential<double> net;
  net.Add(std::make_unique<MaxPoolGroups<double>>(2, 3));
  Eigen::MatrixXd x(2, 3);
  x << 1.0, 4.0, 4.0,  //
      7.0, 7.0, 7.0;
  Sequential<double>::Workspace ws;
  EXPECT_EQ(net.Forward(x, &ws), Eigen::Vector2d(4.0, 7.0));
  Eigen::MatrixXd dx;
  net.Backward(Eigen::Vector2d(1.0, 2.0), &ws, &dx, nullptr);
  Eigen::MatrixXd expected(2, 3);
  expected << 0.0, 1.0, 0.0,  //
      2.0, 0.0, 0.0;
  EXPECT_EQ(dx, expected);
}

TEST(NnMaxPoolGroups, RejectsColumnsNotAMultipleOfTheGroup) {
  Sequential<float> net;
  net.Add(std::make_unique<MaxPoolGroups<float>>(2, 4));
  Sequential<float>::Workspace ws;
  try {
    net.Forward(Eigen::MatrixXf::Zero(2, 6), &ws);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("input columns (6) must be a positive multiple of the group size 4"));
  }
}

TEST(NnGru, MatchesFiniteDifferencesThroughTime) {
  for (bool sequence : {true, false}) {
    SCOPED_TRACE(sequence ? "return_sequence" : "last state");
    GruShape s;
    s.input_dim = 3;
    s.hidden_dim = 4;
    s.seq_len = 4;
    s.return_sequence = sequence;
    Rng rng(81);
    Sequential<double> net;
    net.Add(std::make_unique<Gru<double>>(s)).Add(std::make_unique<Linear<double>>(4, 2));
    const Eigen::MatrixXd x = RandomMatrix(3, 2 * 4, &rng);
    ExpectDerivativesMatch(&net, x, 81);
    FdOptions multi;
    multi.k = 3;
    ExpectDerivativesMatch(&net, x, 82, 1e-6, multi);
    EXPECT_FALSE(net.supports_tangent_backward());
  }
}

TEST(NnGru, MatchesAStepByStepReference) {
  GruShape s;
  s.input_dim = 2;
  s.hidden_dim = 3;
  s.seq_len = 3;
  Rng rng(83);
  Sequential<double> net;
  net.Add(std::make_unique<Gru<double>>(s), &rng);
  const Eigen::VectorXd& p = net.parameters();
  const Index H = 3, in = 2;
  const Eigen::Map<const Eigen::MatrixXd> W_ih(p.data(), 3 * H, in), W_hh(p.data() + 3 * H * in, 3 * H, H);
  const Eigen::Map<const Eigen::VectorXd> b_ih(p.data() + 3 * H * (in + H), 3 * H);
  const Eigen::Map<const Eigen::VectorXd> b_hh(p.data() + 3 * H * (in + H + 1), 3 * H);
  const Eigen::MatrixXd x = RandomMatrix(2, 2 * 3, &rng);
  Sequential<double>::Workspace ws;
  const Eigen::MatrixXd y = net.Forward(x, &ws);
  auto sigmoid = [](const Eigen::VectorXd& v) {
    return Eigen::VectorXd((1.0 + (-v.array()).exp()).inverse());
  };
  for (Index b = 0; b < 2; ++b) {
    Eigen::VectorXd h = Eigen::VectorXd::Zero(H);
    for (Index t = 0; t < 3; ++t) {
      const Eigen::VectorXd gi = W_ih * x.col(b * 3 + t) + b_ih, gh = W_hh * h + b_hh;
      const Eigen::VectorXd r = sigmoid(gi.head(H) + gh.head(H)),
                            z = sigmoid(gi.segment(H, H) + gh.segment(H, H));
      const Eigen::VectorXd n = (gi.tail(H) + r.cwiseProduct(gh.tail(H))).array().tanh();
      h = (1.0 - z.array()) * n.array() + z.array() * h.array();
      EXPECT_LT((y.col(b * 3 + t) - h).cwiseAbs().maxCoeff(), 1e-14);
    }
  }
  EXPECT_THAT(net.parameter_tensors()[1].name, ::testing::StrEq("0.weight_hh"));
}

TEST(NnGru, TangentBackwardIsRefusedClearly) {
  GruShape s;
  Sequential<double> net;
  net.Add(std::make_unique<Gru<double>>(s));
  Sequential<double>::Workspace ws;
  net.Forward(Eigen::MatrixXd::Ones(1, 1), &ws);
  net.Tangent(Eigen::MatrixXd::Ones(1, 1), &ws);
  Eigen::MatrixXd xbar;
  try {
    net.TangentBackward(Eigen::MatrixXd(), Eigen::MatrixXd::Ones(1, 1), &ws, &xbar, nullptr, nullptr);
    FAIL();
  } catch (const std::logic_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("layer 0 (Gru) does not implement TangentBackward"));
  }
}

}  // namespace
}  // namespace difftop::nn
