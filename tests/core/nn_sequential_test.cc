// Sequential networks and MLPs: finite differences for every activation with and without LayerNorm,
// multi-column tangents, float / double agreement, threads, errors.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <thread>

#include "core/nn/sequential.h"
#include "tests/core/nn_testing.h"
#include "tests/core/scratch_dir_testing.h"

namespace difftop::nn {
namespace {

using testing::ExpectDerivativesMatch;
using testing::FdOptions;
using ::testing::HasSubstr;
using testing::RandomMatrix;

TEST(NnSequential, MlpsMatchFiniteDifferencesForEveryActivation) {
  for (Activation a : {Activation::kReLU, Activation::kELU, Activation::kMish, Activation::kTanh}) {
    for (bool layer_norm : {false, true}) {
      for (Activation out : {Activation::kIdentity, Activation::kTanh}) {
        SCOPED_TRACE(std::string(ActivationName(a)) + (layer_norm ? " + layer_norm" : "") + " -> " +
                     ActivationName(out));
        for (uint64_t seed : {101, 102}) {
          Rng rng(seed);
          Sequential<double> net = MakeMlp<double>({5, 7, 6, 3}, a, layer_norm, out, &rng);
          ExpectDerivativesMatch(&net, RandomMatrix(5, 3, &rng), seed);
        }
        FdOptions multi;
        multi.k = 3;
        Rng rng(103);
        Sequential<double> net = MakeMlp<double>({4, 6, 2}, a, layer_norm, out, &rng);
        ExpectDerivativesMatch(&net, RandomMatrix(4, 2, &rng), 103, 1e-6, multi);
      }
    }
  }
}

TEST(NnSequential, JacobianProductsAreConsistent) {
  // u^T (J v) == (J^T u)^T v, and Jvp with K = n identity columns is the full Jacobian.
  Rng rng(111);
  Sequential<double> net = MakeMlp<double>({4, 8, 3}, Activation::kMish, true, Activation::kIdentity, &rng);
  Sequential<double>::Workspace ws;
  const Eigen::MatrixXd x = RandomMatrix(4, 1, &rng), u = RandomMatrix(3, 1, &rng),
                        v = RandomMatrix(4, 1, &rng);
  net.Forward(x, &ws);
  const double ujv = u.col(0).dot(net.Jvp(v, &ws).col(0));
  Eigen::MatrixXd jtu;
  net.Vjp(u, &ws, &jtu);
  EXPECT_NEAR(ujv, jtu.col(0).dot(v.col(0)), 1e-12);
  const Eigen::MatrixXd J = net.Jvp(Eigen::MatrixXd::Identity(4, 4), &ws);  // 3 x 4: the Jacobian
  EXPECT_LT((J.transpose() * u - jtu).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(NnSequential, FloatAndDoubleAgree) {
  Rng rng(121);
  Sequential<double> d = MakeMlp<double>({6, 16, 16, 4}, Activation::kELU, true, Activation::kIdentity, &rng);
  Sequential<float> f = MakeMlp<float>({6, 16, 16, 4}, Activation::kELU, true, Activation::kIdentity, &rng);
  f.set_parameters(d.parameters().cast<float>());
  const Eigen::MatrixXd x = RandomMatrix(6, 5, &rng), dy = RandomMatrix(4, 5, &rng),
                        v = RandomMatrix(6, 5, &rng);
  Sequential<double>::Workspace wd;
  Sequential<float>::Workspace wf;
  const Eigen::MatrixXd yd = d.Forward(x, &wd);
  const Eigen::MatrixXf yf = f.Forward(x.cast<float>(), &wf);
  EXPECT_LT(numdiff::Compare(yf.cast<double>(), yd).error, 1e-5);
  Eigen::VectorXd gd = Eigen::VectorXd::Zero(d.num_parameters());
  Eigen::VectorXf gf = Eigen::VectorXf::Zero(f.num_parameters());
  Eigen::MatrixXd dxd;
  Eigen::MatrixXf dxf;
  d.Backward(dy, &wd, &dxd, &gd);
  f.Backward(dy.cast<float>(), &wf, &dxf, &gf);
  EXPECT_LT(numdiff::Compare(dxf.cast<double>(), dxd).error, 1e-5);
  EXPECT_LT(numdiff::Compare(gf.cast<double>(), gd).error, 1e-5);
  EXPECT_LT(numdiff::Compare(f.Tangent(v.cast<float>(), &wf).cast<double>(), d.Tangent(v, &wd)).error, 1e-5);
  Eigen::MatrixXd xbd, vbd;
  Eigen::MatrixXf xbf, vbf;
  d.TangentBackward(Eigen::MatrixXd(), dy, &wd, &xbd, &vbd, nullptr);
  f.TangentBackward(Eigen::MatrixXf(), dy.cast<float>(), &wf, &xbf, &vbf, nullptr);
  EXPECT_LT(numdiff::Compare(xbf.cast<double>(), xbd).error, 1e-4);
  EXPECT_LT(numdiff::Compare(vbf.cast<double>(), vbd).error, 1e-5);
}

TEST(NnSequential, OneNetworkManyThreadsOneWorkspaceEach) {
  Rng rng(131);
  const Sequential<float> net =
      MakeMlp<float>({8, 32, 32, 4}, Activation::kReLU, false, Activation::kIdentity, &rng);
  const Eigen::MatrixXf x = RandomMatrix(8, 3, &rng).cast<float>();
  Sequential<float>::Workspace ws;
  const Eigen::MatrixXf expected = net.Forward(x, &ws);
  std::vector<Eigen::MatrixXf> results(4);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      Sequential<float>::Workspace mine;
      for (int i = 0; i < 50; ++i) results[t] = net.Forward(x, &mine);
    });
  }
  for (std::thread& t : threads) t.join();
  for (const Eigen::MatrixXf& r : results) EXPECT_EQ(r, expected);
}

TEST(NnSequential, ParameterTensorsAreNamedLikeTorch) {
  Rng rng(141);
  const Sequential<float> net =
      MakeMlp<float>({36, 256, 256, 32}, Activation::kELU, false, Activation::kIdentity, &rng);
  const std::vector<ParameterTensor> t = net.parameter_tensors();
  ASSERT_EQ(t.size(), 6u);
  EXPECT_EQ(t[0].name, "0.weight");
  EXPECT_EQ(t[0].shape, (std::vector<int64_t>{256, 36}));
  EXPECT_EQ(t[2].name, "2.weight");  // layers: 0 Linear, 1 ELU, 2 Linear, 3 ELU, 4 Linear
  EXPECT_EQ(t[5].name, "4.bias");
  EXPECT_EQ(t[5].offset, net.num_parameters() - 32);
  EXPECT_EQ(net.num_parameters(), 36 * 256 + 256 + 256 * 256 + 256 + 256 * 32 + 32);
  EXPECT_THAT(net.Summary(), HasSubstr("1: elu 256 -> 256 (0 parameters)"));
  // Kaiming uniform with ReLU-family gain: |w| <= sqrt(2) * sqrt(3 / fan_in); biases zero.
  const Eigen::Map<const Eigen::MatrixXf> w0(net.parameters().data(), 256, 36);
  EXPECT_LE(w0.cwiseAbs().maxCoeff(), std::sqrt(2.0f) * std::sqrt(3.0f / 36.0f));
  EXPECT_GT(w0.cwiseAbs().maxCoeff(), 0.9f * std::sqrt(2.0f) * std::sqrt(3.0f / 36.0f));
  EXPECT_EQ(net.parameters().segment(t[1].offset, 256).cwiseAbs().maxCoeff(), 0.0f);
}

TEST(NnSequential, ZeroInitializedLastLayerOutputsZero) {
  Rng rng(151);
  Sequential<double> net = MakeMlp<double>({3, 8, 2}, Activation::kReLU, false, Activation::kIdentity, &rng);
  net.InitializeLayer(net.num_layers() - 1, {InitScheme::kZero, 1.0}, &rng);
  Sequential<double>::Workspace ws;
  EXPECT_EQ(net.Forward(RandomMatrix(3, 4, &rng), &ws), Eigen::MatrixXd::Zero(2, 4));
  // ... but gradients still flow into its weight.
  Eigen::VectorXd g = Eigen::VectorXd::Zero(net.num_parameters());
  net.Backward(Eigen::MatrixXd::Ones(2, 4), &ws, nullptr, &g);
  EXPECT_GT(g.tail(2 * 8 + 2).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_THROW(net.InitializeLayer(1, {InitScheme::kOrthogonal, 1.0}, &rng), std::invalid_argument);
}

TEST(NnSequential, MakeMlpFromYaml) {
  const MlpConfig c = LoadYamlString<MlpConfig>("hidden_dims: [16, 8]\nactivation: mish\nlayer_norm: true\n",
                                                "mlp.yaml", "head");
  Rng rng(161);
  const Sequential<float> net = MakeMlp<float>(10, 4, c, &rng);
  EXPECT_EQ(net.num_layers(), 3 + 3 + 1);
  EXPECT_EQ(net.layer(1).type_name(), "LayerNorm");
  EXPECT_EQ(net.layer(2).type_name(), "mish");
  EXPECT_EQ(net.out_rows(), 4);
  try {
    LoadYamlString<MlpConfig>("activation: gelu\n", "mlp.yaml", "head");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(),
                HasSubstr("mlp.yaml:1:1: 'activation' in head = 'gelu': expected activation to be one of"));
  }
  const MlpConfig d = LoadYamlString<MlpConfig>("dropout: 0.1\n", "mlp.yaml", "head");
  EXPECT_EQ(MakeMlp<float>(10, 4, d, &rng).layer(2).type_name(), "Dropout");
}

TEST(NnSequential, MakeMlpChecksAConfigBuiltInCode) {
  Rng rng(162);
  auto message = [&](const MlpConfig& c) {
    return ::difftop::testing::ErrorOf<std::invalid_argument>([&] { MakeMlp<float>(4, 2, c, &rng); });
  };
  MlpConfig c;
  c.dropout = 2.0;
  EXPECT_THAT(message(c), HasSubstr("MakeMlp: invalid config: dropout = 2.0 is out of range: expected 0.0 <= "
                                    "dropout <= 0.95"));
  c = MlpConfig{};
  c.hidden_dims = {8, 0};
  EXPECT_THAT(message(c), HasSubstr("MakeMlp: invalid config: hidden_dims[1] = 0.0 is out of range"));
  c = MlpConfig{};
  c.output_activation = static_cast<Activation>(9);
  EXPECT_THAT(message(c), HasSubstr("MakeMlp: invalid config: output_activation = 9: not a valid value (valid: "
                                    "identity, relu, elu, mish, tanh)"));
  // The enums are read and written by name.
  c = MlpConfig{};
  c.activation = Activation::kTanh;
  c.output_activation = Activation::kELU;
  EXPECT_THAT(ToYaml(c), HasSubstr("activation: tanh"));
  EXPECT_THAT(ToYaml(c), HasSubstr("output_activation: elu"));
  const MlpConfig back = LoadYamlString<MlpConfig>(ToYaml(c), "mlp.yaml", "head");
  EXPECT_EQ(back.activation, Activation::kTanh);
  EXPECT_EQ(back.output_activation, Activation::kELU);
  EXPECT_EQ(message(back), "");
}

TEST(NnSequential, ShapeAndOrderErrorsAreExplicit) {
  Rng rng(171);
  const Sequential<float> net =
      MakeMlp<float>({3, 4, 2}, Activation::kReLU, false, Activation::kIdentity, &rng);
  Sequential<float>::Workspace ws;
  auto message = [](auto f) -> std::string {
    try {
      f();
    } catch (const std::exception& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_THAT(message([&] { net.Backward(Eigen::MatrixXf::Zero(2, 1), &ws, nullptr, nullptr); }),
              HasSubstr("call Forward with this workspace first"));
  EXPECT_THAT(message([&] { net.Forward(Eigen::MatrixXf::Zero(4, 2), &ws); }),
              HasSubstr("expected 3 input rows, got 4 x 2"));
  net.Forward(Eigen::MatrixXf::Zero(3, 2), &ws);
  EXPECT_THAT(message([&] { net.Backward(Eigen::MatrixXf::Zero(2, 3), &ws, nullptr, nullptr); }),
              HasSubstr("dY must be 2 x 2 (the output), got 2 x 3"));
  Eigen::VectorXf small(3);
  EXPECT_THAT(message([&] { net.Backward(Eigen::MatrixXf::Zero(2, 2), &ws, nullptr, &small); }),
              HasSubstr("grad must have 26 entries, got 3"));
  EXPECT_THAT(message([&] { net.Tangent(Eigen::MatrixXf::Zero(3, 3), &ws); }),
              HasSubstr("a positive multiple of 2 columns, got 3 x 3"));
  net.Tangent(Eigen::MatrixXf::Zero(3, 4), &ws);  // K = 2
  EXPECT_THAT(message([&] {
                net.TangentBackward(Eigen::MatrixXf(), Eigen::MatrixXf::Zero(2, 2), &ws, nullptr, nullptr,
                                    nullptr);
              }),
              HasSubstr("K = 1"));
  Sequential<float> bad;
  bad.Add(std::make_unique<Linear<float>>(3, 4));
  EXPECT_THAT(message([&] { bad.Add(std::make_unique<Linear<float>>(5, 2)); }),
              HasSubstr("layer 1 (Linear) takes 5 rows, but the network outputs 4"));
}

TEST(NnSequential, CopiesAreIndependentAndWorkspacesRebind) {
  Rng rng(181);
  Sequential<double> a = MakeMlp<double>({3, 5, 2}, Activation::kTanh, false, Activation::kIdentity, &rng);
  Sequential<double> b = a;
  (*b.mutable_parameters())(0) += 1.0;
  const Eigen::MatrixXd x = RandomMatrix(3, 2, &rng);
  Sequential<double>::Workspace ws;
  const Eigen::MatrixXd ya = a.Forward(x, &ws);
  const Eigen::MatrixXd yb = b.Forward(x, &ws);  // same workspace, other network
  EXPECT_NE(ya, yb);
  EXPECT_EQ(a.Forward(x, &ws), ya);
  EXPECT_THROW(b.Backward(Eigen::MatrixXd::Zero(2, 2), &ws, nullptr, nullptr), std::logic_error);
  // A moved-from network does not match the workspace of the network it moved into.
  Sequential<double> c = std::move(a);
  EXPECT_EQ(c.Forward(x, &ws), ya);
  EXPECT_EQ(a.num_layers(), 0);
  EXPECT_THROW(a.Backward(Eigen::MatrixXd::Zero(2, 2), &ws, nullptr, nullptr), std::logic_error);
}

}  // namespace
}  // namespace difftop::nn

namespace difftop::nn {
namespace {

TEST(SequentialForwardTangent, EqualsForwardThenTangent) {
  Rng rng(21);
  for (bool layer_norm : {false, true}) {
    Sequential<double> net = MakeMlp<double>({5, 16, 16, 3}, Activation::kELU, layer_norm, Activation::kTanh, &rng);
    const Matrix<double> X = Matrix<double>::Random(5, 2), Xdot = Matrix<double>::Random(5, 6);  // K = 3
    Sequential<double>::Workspace a, b;
    const Matrix<double> y1 = net.Forward(X, &a);
    const Matrix<double> yd1 = net.Tangent(Xdot, &a);
    const Matrix<double> y2 = net.ForwardTangent(X, Xdot, &b);
    const Matrix<double> yd2 = Sequential<double>::output_tangent(b);
    EXPECT_LE((y1 - y2).cwiseAbs().maxCoeff(), 1e-13);
    EXPECT_LE((yd1 - yd2).cwiseAbs().maxCoeff(), 1e-13);
    // The workspace is ready for TangentBackward after either path (K = 1 here).
    const Matrix<double> v = Xdot.leftCols(2), u = Matrix<double>::Random(3, 2);
    Matrix<double> xb1, xdb1, xb2, xdb2;
    net.Forward(X, &a);
    net.Tangent(v, &a);
    net.TangentBackward(u, u, &a, &xb1, &xdb1, nullptr);
    net.ForwardTangent(X, v, &b);
    net.TangentBackward(u, u, &b, &xb2, &xdb2, nullptr);
    EXPECT_LE((xb1 - xb2).cwiseAbs().maxCoeff(), 1e-13);
    EXPECT_LE((xdb1 - xdb2).cwiseAbs().maxCoeff(), 1e-13);
  }
}

// Shared-input forward (IBC's energy on [features; action]): the stacked input of group g's columns.
Matrix<float> StackShared(const Matrix<float>& S, const Matrix<float>& O, Index group) {
  Matrix<float> x(S.rows() + O.rows(), O.cols());
  for (Index c = 0; c < O.cols(); ++c) x.col(c) << S.col(c / group), O.col(c);
  return x;
}

float MaxAbs(const Matrix<float>& m) { return m.cwiseAbs().maxCoeff(); }

TEST(SequentialForwardShared, EqualsForwardAndBackwardOnTheStackedInput) {
  Rng rng(31);
  Sequential<float> net = MakeMlp<float>({40, 64, 32, 1}, Activation::kReLU, false, Activation::kIdentity, &rng);
  const Index groups = 5, group = 33, s = 36;
  const Matrix<float> S = RandomMatrix(s, groups, &rng).cast<float>();
  const Matrix<float> O = RandomMatrix(4, groups * group, &rng).cast<float>();
  const Matrix<float> dy = RandomMatrix(1, groups * group, &rng).cast<float>();
  Sequential<float>::Workspace a, b;
  const Matrix<float> y_ref = net.Forward(StackShared(S, O, group), &a);
  Matrix<float> dx_ref;
  Vector<float> grad_ref = Vector<float>::Zero(net.num_parameters());
  net.Backward(dy, &a, &dx_ref, &grad_ref);
  const Matrix<float> y = net.ForwardShared(S, O, group, &b);
  Matrix<float> dS, dO;
  Vector<float> grad = Vector<float>::Zero(net.num_parameters());
  net.BackwardShared(dy, &b, &dS, &dO, &grad);
  EXPECT_LE(MaxAbs(y - y_ref), 1e-5f * MaxAbs(y_ref));
  EXPECT_LE((grad - grad_ref).cwiseAbs().maxCoeff(), 1e-5f * grad_ref.cwiseAbs().maxCoeff());
  // dS: each group's columns of the shared rows' gradient summed; dO: the own rows' gradient.
  Matrix<float> dS_ref(s, groups);
  for (Index g = 0; g < groups; ++g) dS_ref.col(g) = dx_ref.block(0, g * group, s, group).rowwise().sum();
  EXPECT_LE(MaxAbs(dS - dS_ref), 1e-5f * MaxAbs(dS_ref));
  EXPECT_LE(MaxAbs(dO - dx_ref.bottomRows(4)), 1e-5f * MaxAbs(dx_ref));
  EXPECT_GT(MaxAbs(dS), 1e-3f);
  EXPECT_GT(MaxAbs(dO), 1e-3f);
  // Without outputs requested, the parameter gradient is the same.
  Vector<float> grad_only = Vector<float>::Zero(net.num_parameters());
  net.BackwardShared(dy, &b, nullptr, nullptr, &grad_only);
  EXPECT_TRUE(grad_only == grad);
}

TEST(SequentialForwardShared, MatchesFiniteDifferencesInDouble) {
  Rng rng(32);
  Sequential<double> net = MakeMlp<double>({7, 9, 1}, Activation::kMish, true, Activation::kIdentity, &rng);
  const Index groups = 2, group = 3;
  const Matrix<double> S = RandomMatrix(5, groups, &rng), O = RandomMatrix(2, groups * group, &rng);
  const Matrix<double> u = RandomMatrix(1, groups * group, &rng);
  Sequential<double>::Workspace ws;
  // L(S, O, theta) = <u, f(S, O)>.
  auto loss = [&](const Matrix<double>& s_in, const Matrix<double>& o_in) {
    return (u.array() * net.ForwardShared(s_in, o_in, group, &ws).array()).sum();
  };
  loss(S, O);
  Matrix<double> dS, dO;
  Vector<double> grad = Vector<double>::Zero(net.num_parameters());
  net.BackwardShared(u, &ws, &dS, &dO, &grad);
  const double h = 1e-6;
  for (Index i = 0; i < S.size(); ++i) {
    Matrix<double> sp = S, sm = S;
    sp.data()[i] += h;
    sm.data()[i] -= h;
    EXPECT_NEAR(dS.data()[i], (loss(sp, O) - loss(sm, O)) / (2 * h), 1e-7) << "S entry " << i;
  }
  for (Index i = 0; i < O.size(); ++i) {
    Matrix<double> op = O, om = O;
    op.data()[i] += h;
    om.data()[i] -= h;
    EXPECT_NEAR(dO.data()[i], (loss(S, op) - loss(S, om)) / (2 * h), 1e-7) << "O entry " << i;
  }
  const Vector<double> theta = net.parameters();
  for (Index j = 0; j < theta.size(); ++j) {
    Vector<double> tp = theta, tm = theta;
    tp(j) += h;
    tm(j) -= h;
    net.set_parameters(tp);
    const double lp = loss(S, O);
    net.set_parameters(tm);
    const double lm = loss(S, O);
    EXPECT_NEAR(grad(j), (lp - lm) / (2 * h), 1e-7) << "parameter " << j;
  }
}

TEST(SequentialForwardShared, ErrorsNameTheShapesAndTheOrder) {
  Rng rng(33);
  Sequential<float> net = MakeMlp<float>({6, 8, 1}, Activation::kReLU, false, Activation::kIdentity, &rng);
  Sequential<float>::Workspace ws;
  const Matrix<float> S = Matrix<float>::Zero(4, 2), O = Matrix<float>::Zero(2, 6);
  try {
    net.ForwardShared(S, Matrix<float>::Zero(3, 6), 3, &ws);
    ADD_FAILURE() << "no exception for O with the wrong rows";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("O 3 x 6"));
  }
  EXPECT_THROW(net.ForwardShared(S, O, 4, &ws), std::invalid_argument);  // 6 columns are not 2 groups of 4
  net.ForwardShared(S, O, 3, &ws);
  Matrix<float> dx;
  try {
    net.Backward(Matrix<float>::Zero(1, 6), &ws, &dx, nullptr);
    ADD_FAILURE() << "Backward after ForwardShared did not throw";
  } catch (const std::logic_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("BackwardShared"));
  }
  EXPECT_THROW(net.Tangent(Matrix<float>::Zero(6, 6), &ws), std::logic_error);
  net.Forward(Matrix<float>::Zero(6, 6), &ws);
  EXPECT_THROW(net.BackwardShared(Matrix<float>::Zero(1, 6), &ws, nullptr, nullptr, nullptr), std::logic_error);
  Sequential<float> relu_first;
  relu_first.Add(std::make_unique<ActivationLayer<float>>(Activation::kReLU, 6));
  try {
    relu_first.ForwardShared(S, O, 3, &ws);
    ADD_FAILURE() << "ForwardShared on a network without a first Linear did not throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("first layer must be Linear"));
  }
}

}  // namespace
}  // namespace difftop::nn
