// The encoder base class (perception/encoder.h): the [features; proprio] layout, per-sample columns,
// float against double and clones, and the batch checks of Encode / Backward.
#include "perception/encoder.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/perception/encoder_testing.h"

namespace difftop {
namespace {

using testing::Dims;
using testing::ErrorOf;
using ::testing::HasSubstr;
using testing::RandomBatch;
using testing::SmallConfig;
using Mat = Eigen::MatrixXd;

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

TEST(Encoders, BatchErrorsNameTheProblem) {
  const ObsDims state = Dims(3, 2, {}, 0, 0);
  Rng rng(1);
  auto enc = MakeEncoder<float>(SmallConfig(), "state", state, 2, &rng);
  Encoder<float>::Workspace ws;
  Eigen::MatrixXf z;
  EXPECT_THAT(ErrorOf<std::logic_error>([&] { enc->Backward(Eigen::MatrixXf::Zero(11, 1), &ws, nullptr); }),
              HasSubstr("state encoder: call Encode with this workspace before Backward"));
  ObsBatch wrong;
  wrong.Resize(state, 2, 3);
  EXPECT_THAT(ErrorOf<std::invalid_argument>([&] { enc->Encode(wrong, {}, &z, &ws); }),
              HasSubstr("the batch has windows of 3 frames"));
  ObsDims other = state;
  other.state_dim = 4;
  wrong.Resize(other, 2, 2);
  EXPECT_THAT(ErrorOf<std::invalid_argument>([&] { enc->Encode(wrong, {}, &z, &ws); }),
              HasSubstr("state is 8 x 2, expected 4 x 2"));
  ObsBatch right;
  right.Resize(state, 2, 2);
  enc->Encode(right, {}, &z, &ws);
  EXPECT_THAT(
      ErrorOf<std::invalid_argument>([&] { enc->Backward(Eigen::MatrixXf::Zero(11, 3), &ws, nullptr); }),
      HasSubstr("dL_dz must be 11 x 2, got 11 x 3"));
}

}  // namespace
}  // namespace difftop
