// Encoders: finite-difference checks (double) of every encoder's Backward w.r.t. its parameters and its
// continuous inputs (proprio, state, points), the [features; proprio] layout, the image preprocessing
// (resize, random shift), PointNet's symmetry, and the errors.
#include "perception/encoders.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "core/errors.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;
using Mat = Eigen::MatrixXd;

template <class E, class F>
std::string ErrorOf(F f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return "";
}

// Relative error: max |a - b| / max(1, max |b|).
double RelErr(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  EXPECT_EQ(a.rows(), b.rows());
  EXPECT_EQ(a.cols(), b.cols());
  if (a.size() == 0) return 0.0;
  return (a - b).cwiseAbs().maxCoeff() / std::max(1.0, b.cwiseAbs().maxCoeff());
}

// Central differences of f() w.r.t. every entry of *x, step cbrt(eps) * max(1, |x|).
Eigen::MatrixXd NumericGradient(Eigen::MatrixXd* x, const std::function<double()>& f) {
  Eigen::MatrixXd g(x->rows(), x->cols());
  const double base_h = std::cbrt(std::numeric_limits<double>::epsilon());
  for (Eigen::Index i = 0; i < x->size(); ++i) {
    const double x0 = x->data()[i], h = base_h * std::max(1.0, std::abs(x0));
    x->data()[i] = x0 + h;
    const double fp = f();
    x->data()[i] = x0 - h;
    const double fm = f();
    x->data()[i] = x0;
    g.data()[i] = (fp - fm) / (2 * h);
  }
  return g;
}

ObsDims Dims(int P, int S, std::vector<CameraDims> cams, int point_rows, int N) {
  ObsDims d;
  d.proprio_dim = P;
  d.state_dim = S;
  d.cameras = std::move(cams);
  d.point_rows = point_rows;
  d.num_points = N;
  return d;
}

ObsBatchT<double> RandomBatch(const ObsDims& dims, int B, int n_obs, Rng* rng) {
  ObsBatchT<double> obs;
  obs.Resize(dims, B, n_obs);
  for (Eigen::Index i = 0; i < obs.proprio.size(); ++i) obs.proprio.data()[i] = rng->Uniform(-1, 1);
  for (Eigen::Index i = 0; i < obs.state.size(); ++i) obs.state.data()[i] = rng->Uniform(-1, 1);
  for (Eigen::Index i = 0; i < obs.points.size(); ++i) obs.points.data()[i] = rng->Uniform(-0.3, 0.3);
  for (auto& img : obs.rgb) {
    for (auto& px : img) px = static_cast<uint8_t>(rng->UniformInt(256));
  }
  return obs;
}

void RandomizeParameters(Encoder<double>* enc, Rng* rng, double scale = 0.5) {
  Eigen::VectorXd* p = enc->mutable_parameters();
  for (Eigen::Index i = 0; i < p->size(); ++i) (*p)(i) = rng->Uniform(-scale, scale);
}

struct FdResult {
  double parameters = -1, proprio = -1, state = -1, points = -1;
};

// Checks Backward against finite differences of S = <R, Encode(obs)>. Training mode draws the same
// augmentation in every evaluation (a fresh Rng(aug_seed) each time).
FdResult CheckEncoder(Encoder<double>* enc, ObsBatchT<double> obs, bool training, uint64_t seed) {
  Rng rng(seed);
  const Mat R = Mat::NullaryExpr(enc->latent_dim(), obs.batch_size, [&] { return rng.Uniform(-1, 1); });
  const uint64_t aug_seed = seed + 1;
  auto objective = [&] {
    Encoder<double>::Workspace ws;
    Rng aug(aug_seed);
    Mat z;
    enc->Encode(obs, {training, &aug}, &z, &ws);
    return (R.array() * z.array()).sum();
  };
  Encoder<double>::Workspace ws;
  Rng aug(aug_seed);
  Mat z;
  enc->Encode(obs, {training, &aug}, &z, &ws);
  Eigen::VectorXd grad = Eigen::VectorXd::Zero(enc->num_parameters());
  ObsBatchT<double> d_obs;
  enc->Backward(R, &ws, &grad, &d_obs);
  FdResult r;
  Eigen::MatrixXd theta = enc->parameters();
  const Eigen::MatrixXd fd_theta = NumericGradient(&theta, [&] {
    enc->set_parameters(theta);
    return objective();
  });
  enc->set_parameters(theta);
  r.parameters = RelErr(grad, fd_theta);
  r.proprio = RelErr(d_obs.proprio, NumericGradient(&obs.proprio, objective));
  if (obs.state.size() > 0) r.state = RelErr(d_obs.state, NumericGradient(&obs.state, objective));
  if (obs.points.size() > 0) r.points = RelErr(d_obs.points, NumericGradient(&obs.points, objective));
  return r;
}

EncoderConfig SmallConfig() {
  EncoderConfig c;
  c.latent_dim = 5;
  c.state.hidden_dims = {7, 6};
  c.image.image_size = 11;
  c.image.channels = 3;
  c.image.kernels = {3, 3};
  c.image.strides = {2, 1};
  c.image.random_shift_pad = 2;
  c.pointnet.point_dims = {4, 6};
  return c;
}

TEST(StateEncoder, BackwardMatchesFiniteDifferences) {
  const ObsDims dims = Dims(3, 2, {}, 0, 0);
  for (const std::string act : {"relu", "elu", "tanh"}) {
    EncoderConfig c = SmallConfig();
    c.state.activation = act;
    c.state.layer_norm = act == "elu";
    Rng rng(3);
    auto enc = MakeEncoder<double>(c, "state", dims, 2, &rng);
    RandomizeParameters(enc.get(), &rng);
    const FdResult r = CheckEncoder(enc.get(), RandomBatch(dims, 3, 2, &rng), false, 11);
    EXPECT_LT(r.parameters, 1e-7) << act;
    EXPECT_LT(r.proprio, 1e-7) << act;
    EXPECT_LT(r.state, 1e-7) << act;
  }
}

TEST(ImageEncoder, BackwardMatchesFiniteDifferencesWithResizeAndShift) {
  // Camera "front" at the encoder's size, "side" larger (resized); two frames each.
  const ObsDims dims = Dims(2, 0, {{"front", 11, 11}, {"side", 14, 17}}, 0, 0);
  for (bool training : {false, true}) {
    for (bool trunk : {false, true}) {
      EncoderConfig c = SmallConfig();
      c.image.layer_norm = c.image.tanh = trunk;
      Rng rng(5);
      auto enc = MakeEncoder<double>(c, "rgb", dims, 2, &rng);
      RandomizeParameters(enc.get(), &rng, 0.3);
      const FdResult r = CheckEncoder(enc.get(), RandomBatch(dims, 2, 2, &rng), training, 17);
      EXPECT_LT(r.parameters, 1e-7) << training << trunk;
      EXPECT_LT(r.proprio, 1e-7);
    }
  }
}

TEST(PointNetEncoder, BackwardMatchesFiniteDifferencesInParametersAndPoints) {
  for (bool color : {false, true}) {
    const ObsDims dims = Dims(2, 0, {}, color ? 6 : 3, 5);
    EncoderConfig c = SmallConfig();
    c.pointnet.color = color;
    c.pointnet.layer_norm = c.pointnet.tanh = color;
    Rng rng(7);
    auto enc = MakeEncoder<double>(c, "pointcloud", dims, 2, &rng);
    RandomizeParameters(enc.get(), &rng);
    const FdResult r = CheckEncoder(enc.get(), RandomBatch(dims, 3, 2, &rng), false, 23);
    EXPECT_LT(r.parameters, 1e-7) << color;
    EXPECT_LT(r.proprio, 1e-7);
    EXPECT_LT(r.points, 1e-7) << color;
  }
}

TEST(PointNetEncoder, DefaultWidthsMatchDiffTopsPointNet) {
  const ObsDims dims = Dims(6, 0, {}, 3, 16);
  EncoderConfig c;
  c.latent_dim = 64;
  Rng rng(1);
  auto enc = MakeEncoder<float>(c, "pointcloud", dims, 2, &rng);
  EXPECT_EQ(enc->kind(), "pointnet");
  EXPECT_EQ(enc->network().Summary(),
            "0: Linear 3 -> 64 (256 parameters)\n1: LayerNorm 64 -> 64 (128 parameters)\n2: relu 64 -> 64 (0 "
            "parameters)\n"
            "3: Linear 64 -> 128 (8320 parameters)\n4: LayerNorm 128 -> 128 (256 parameters)\n"
            "5: relu 128 -> 128 (0 parameters)\n6: Linear 128 -> 256 (33024 parameters)\n"
            "7: LayerNorm 256 -> 256 (512 parameters)\n8: relu 256 -> 256 (0 parameters)\n"
            "9: MaxPoolGroups 256 -> 256 (0 parameters)\n10: ConcatGroupedColumns 256 -> 512 (0 parameters)\n"
            "11: Linear 512 -> 64 (32832 parameters)\n");
  EXPECT_EQ(enc->latent_dim(), 64 + 2 * 6);
}

TEST(ImageEncoder, DefaultIsDrqsFourLayersOf32Channels) {
  const ObsDims dims = Dims(6, 0, {{"front", 84, 84}}, 0, 0);
  EncoderConfig c;
  c.latent_dim = 50;
  Rng rng(1);
  auto enc = MakeEncoder<float>(c, "rgb", dims, 2, &rng);
  EXPECT_EQ(enc->network().Summary(),
            "0: Conv2d 42336 -> 53792 (1760 parameters)\n1: relu 53792 -> 53792 (0 parameters)\n"
            "2: Conv2d 53792 -> 48672 (9248 parameters)\n3: relu 48672 -> 48672 (0 parameters)\n"
            "4: Conv2d 48672 -> 43808 (9248 parameters)\n5: relu 43808 -> 43808 (0 parameters)\n"
            "6: Conv2d 43808 -> 39200 (9248 parameters)\n7: relu 39200 -> 39200 (0 parameters)\n"
            "8: Linear 39200 -> 50 (1960050 parameters)\n9: LayerNorm 50 -> 50 (100 parameters)\n"
            "10: tanh 50 -> 50 (0 parameters)\n");
}

TEST(Encoders, OutputIsFeaturesThenTheWindowsProprio) {
  const ObsDims dims = Dims(3, 2, {}, 0, 0);
  Rng rng(2);
  auto enc = MakeEncoder<double>(SmallConfig(), "state", dims, 2, &rng);
  EXPECT_EQ(enc->feature_dim(), 5);
  EXPECT_EQ(enc->latent_dim(), 5 + 2 * 3);
  const ObsBatchT<double> obs = RandomBatch(dims, 4, 2, &rng);
  Encoder<double>::Workspace ws;
  Mat z;
  enc->Encode(obs, {}, &z, &ws);
  ASSERT_EQ(z.rows(), 11);
  ASSERT_EQ(z.cols(), 4);
  EXPECT_EQ(z.bottomRows(6), obs.proprio);
  // Each column depends on its own sample only.
  ObsBatchT<double> changed = obs;
  changed.state(1, 2) += 0.5;
  Mat z2;
  enc->Encode(changed, {}, &z2, &ws);
  EXPECT_EQ(z2.col(0), z.col(0));
  EXPECT_NE(z2.col(2), z.col(2));
}

TEST(ImageEncoder, ResizeOfAnExactlyDoubledImageGivesTheSameLatent) {
  // INTER_AREA halving of an image whose pixels are 2 x 2 blocks gives back the small image exactly.
  const ObsDims small = Dims(1, 0, {{"front", 11, 11}}, 0, 0), big = Dims(1, 0, {{"front", 22, 22}}, 0, 0);
  EncoderConfig c = SmallConfig();
  Rng rng(4);
  auto a = MakeEncoder<double>(c, "rgb", small, 1, &rng);
  auto b = MakeEncoder<double>(c, "rgb", big, 1, &rng);
  b->set_parameters(a->parameters());
  ObsBatchT<double> s = RandomBatch(small, 2, 1, &rng), l;
  l.Resize(big, 2, 1);
  l.proprio = s.proprio;
  for (int n = 0; n < 2; ++n) {
    for (int y = 0; y < 22; ++y) {
      for (int x = 0; x < 22; ++x) {
        for (int k = 0; k < 3; ++k)
          l.rgb[0][((n * 22 + y) * 22 + x) * 3 + k] = s.rgb[0][((n * 11 + y / 2) * 11 + x / 2) * 3 + k];
      }
    }
  }
  Encoder<double>::Workspace ws;
  Mat za, zb;
  a->Encode(s, {}, &za, &ws);
  b->Encode(l, {}, &zb, &ws);
  EXPECT_EQ(za, zb);
}

TEST(ImageEncoder, RandomShiftIsTrainingOnlySeededAndReplicatesTheBorder) {
  const ObsDims dims = Dims(1, 0, {{"front", 11, 11}}, 0, 0);
  Rng rng(6);
  auto enc = MakeEncoder<double>(SmallConfig(), "rgb", dims, 2, &rng);
  const ObsBatchT<double> obs = RandomBatch(dims, 3, 2, &rng);
  Encoder<double>::Workspace ws;
  Mat eval, eval2, train_a, train_b, train_c;
  enc->Encode(obs, {}, &eval, &ws);
  Rng r1(9), r2(9), r3(10);
  enc->Encode(obs, {false, &r1}, &eval2, &ws);
  EXPECT_EQ(eval, eval2) << "no augmentation in evaluation";
  Rng a(9), b(9), d(10);
  enc->Encode(obs, {true, &a}, &train_a, &ws);
  enc->Encode(obs, {true, &b}, &train_b, &ws);
  enc->Encode(obs, {true, &d}, &train_c, &ws);
  EXPECT_EQ(train_a, train_b) << "the same Rng gives the same shifts";
  EXPECT_NE(train_a, eval);
  EXPECT_NE(train_a, train_c);
  // A uniform image is unchanged by any shift (the padding replicates the border).
  ObsBatchT<double> flat = obs;
  for (auto& px : flat.rgb[0]) px = 77;
  Mat f_eval, f_train;
  enc->Encode(flat, {}, &f_eval, &ws);
  Rng e(3);
  enc->Encode(flat, {true, &e}, &f_train, &ws);
  EXPECT_EQ(f_eval, f_train);
  Rng* none = nullptr;
  EXPECT_THAT(ErrorOf<std::logic_error>([&] {
                enc->Encode(obs, {true, none}, &f_train, &ws);
              }),
              HasSubstr("needs ForwardContext::rng"));
}

TEST(PointNetEncoder, IsInvariantToThePointOrderButNotTheFrameOrder) {
  const ObsDims dims = Dims(2, 0, {}, 3, 6);
  Rng rng(8);
  auto enc = MakeEncoder<double>(SmallConfig(), "pointcloud", dims, 2, &rng);
  RandomizeParameters(enc.get(), &rng);
  const ObsBatchT<double> obs = RandomBatch(dims, 2, 2, &rng);
  ObsBatchT<double> permuted = obs, swapped = obs;
  // Reverse the points of frame 1 of sample 0 (columns 6 .. 11).
  for (int n = 0; n < 6; ++n) permuted.points.col(6 + n) = obs.points.col(11 - n);
  // Swap the two frames of sample 1 (columns 12 .. 17 and 18 .. 23).
  swapped.points.middleCols(12, 6) = obs.points.middleCols(18, 6);
  swapped.points.middleCols(18, 6) = obs.points.middleCols(12, 6);
  Encoder<double>::Workspace ws;
  Mat z, zp, zs;
  enc->Encode(obs, {}, &z, &ws);
  enc->Encode(permuted, {}, &zp, &ws);
  enc->Encode(swapped, {}, &zs, &ws);
  EXPECT_LT((z - zp).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_EQ(zs.col(0), z.col(0));
  EXPECT_GT((zs.col(1) - z.col(1)).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(Encoders, FloatMatchesDoubleAndClonesAgree) {
  const ObsDims dims = Dims(2, 0, {}, 3, 6);
  Rng rng(12);
  auto d = MakeEncoder<double>(SmallConfig(), "pointcloud", dims, 2, &rng);
  Rng rng_f(12);
  auto f = MakeEncoder<float>(SmallConfig(), "pointcloud", dims, 2, &rng_f);
  EXPECT_LT((f->parameters().cast<double>() - d->parameters()).cwiseAbs().maxCoeff(), 1e-6);
  const ObsBatchT<double> obs = RandomBatch(dims, 3, 2, &rng);
  ObsBatch obs_f;
  obs_f.Resize(dims, 3, 2);
  obs_f.proprio = obs.proprio.cast<float>();
  obs_f.points = obs.points.cast<float>();
  Encoder<double>::Workspace wd;
  Encoder<float>::Workspace wf;
  Mat zd;
  Eigen::MatrixXf zf, zc;
  d->Encode(obs, {}, &zd, &wd);
  f->Encode(obs_f, {}, &zf, &wf);
  EXPECT_LT((zf.cast<double>() - zd).cwiseAbs().maxCoeff(), 1e-4);
  const std::unique_ptr<Encoder<float>> clone = f->Clone();
  clone->Encode(obs_f, {}, &zc, &wf);
  EXPECT_EQ(zc, zf);
}

TEST(Encoders, ErrorsNameTheProblem) {
  const ObsDims state = Dims(3, 2, {}, 0, 0), points = Dims(3, 0, {}, 3, 4),
                rgb = Dims(3, 0, {{"front", 11, 11}}, 0, 0);
  Rng rng(1);
  EncoderConfig c = SmallConfig();
  c.kind = "image";
  EXPECT_THAT(
      ErrorOf<ConfigError>([&] { MakeEncoder<float>(c, "state", state, 2, &rng); }),
      HasSubstr("encoder.kind 'image' does not fit observation mode 'state' (it needs 'state', or 'auto')"));
  c = SmallConfig();
  c.pointnet.color = true;
  EXPECT_THAT(ErrorOf<ConfigError>([&] { MakeEncoder<float>(c, "pointcloud", points, 2, &rng); }),
              HasSubstr("pointnet.color needs points with colour (6 rows), but the data has 3 rows"));
  c = SmallConfig();
  c.cameras = {"wrist"};
  EXPECT_THAT(ErrorOf<ConfigError>([&] { MakeEncoder<float>(c, "rgb", rgb, 2, &rng); }),
              HasSubstr("encoder.cameras names 'wrist', which the data does not have (cameras: front)"));
  c = SmallConfig();
  c.image.image_size = 8;
  c.image.kernels = {5, 5};
  EXPECT_THAT(ErrorOf<ConfigError>([&] { MakeEncoder<float>(c, "rgb", rgb, 2, &rng); }),
              HasSubstr("conv layer 1 (kernel 5) does not fit its 2 x 2 input"));
  EXPECT_THAT(ErrorOf<ConfigError>([&] { MakeEncoder<float>(SmallConfig(), "depth", rgb, 2, &rng); }),
              HasSubstr("unknown observation mode 'depth'"));
  auto enc = MakeEncoder<float>(SmallConfig(), "state", state, 2, &rng);
  Encoder<float>::Workspace ws;
  Eigen::MatrixXf z;
  EXPECT_THAT(ErrorOf<std::logic_error>([&] { enc->Backward(Eigen::MatrixXf::Zero(11, 1), &ws, nullptr); }),
              HasSubstr("call Encode with this workspace before Backward"));
  ObsBatch wrong;
  wrong.Resize(state, 2, 3);
  EXPECT_THAT(ErrorOf<std::invalid_argument>([&] { enc->Encode(wrong, {}, &z, &ws); }),
              HasSubstr("the batch has windows of 3 frames"));
  ObsDims other = state;
  other.state_dim = 4;
  wrong.Resize(other, 2, 2);
  EXPECT_THAT(ErrorOf<std::invalid_argument>([&] { enc->Encode(wrong, {}, &z, &ws); }),
              HasSubstr("state is 8 x 2, expected 4 x 2"));
}

}  // namespace
}  // namespace difftop
