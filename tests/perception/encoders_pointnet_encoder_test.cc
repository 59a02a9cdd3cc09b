// PointNet (perception/encoders/pointnet_encoder.h): Backward against finite differences in its
// parameters and the points (with and without colour and trunk), its default widths (the DiffTOP code's),
// its symmetry in the points but not the frames, and the colour check.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/errors.h"
#include "perception/encoders/pointnet_encoder.h"
#include "tests/perception/encoder_testing.h"

namespace difftop {
namespace {

using testing::Dims;
using testing::ErrorOf;
using ::testing::HasSubstr;
using testing::RandomBatch;
using testing::SmallConfig;
using Mat = Eigen::MatrixXd;

TEST(PointNetEncoder, BackwardMatchesFiniteDifferencesInParametersAndPoints) {
  for (bool color : {false, true}) {
    const ObsDims dims = Dims(2, 0, {}, color ? 6 : 3, 5);
    EncoderConfig c = SmallConfig();
    c.pointnet.color = color;
    c.pointnet.layer_norm = c.pointnet.tanh = color;
    Rng rng(7);
    auto enc = MakeEncoder<double>(c, "pointcloud", dims, 2, &rng);
    testing::RandomizeParameters(enc.get(), &rng);
    const testing::EncoderFdErrors e =
        testing::CheckEncoderGradients(enc.get(), RandomBatch(dims, 3, 2, &rng), false, 23);
    EXPECT_LT(e.parameters.error, 1e-7) << color << ": " << e.parameters;
    EXPECT_LT(e.proprio.error, 1e-7) << e.proprio;
    EXPECT_LT(e.points.error, 1e-7) << color << ": " << e.points;
  }
}

TEST(PointNetEncoder, DefaultWidthsMatchDiffTopsPointNet) {
  const ObsDims dims = Dims(6, 0, {}, 3, 16);
  EncoderConfig c;
  c.latent_dim = 64;
  Rng rng(1);
  auto enc = MakeEncoder<float>(c, "pointcloud", dims, 2, &rng);
  EXPECT_EQ(enc->kind(), EncoderKind::kPointNet);
  EXPECT_EQ(enc->name(), "pointnet");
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

TEST(PointNetEncoder, IsInvariantToThePointOrderButNotTheFrameOrder) {
  const ObsDims dims = Dims(2, 0, {}, 3, 6);
  Rng rng(8);
  auto enc = MakeEncoder<double>(SmallConfig(), "pointcloud", dims, 2, &rng);
  testing::RandomizeParameters(enc.get(), &rng);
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

TEST(PointNetEncoder, ColourNeedsPointsRecordedWithColour) {
  const ObsDims points = Dims(3, 0, {}, 3, 4);
  Rng rng(1);
  EncoderConfig c = SmallConfig();
  c.pointnet.color = true;
  EXPECT_THAT(ErrorOf<ConfigError>([&] { MakeEncoder<float>(c, "pointcloud", points, 2, &rng); }),
              HasSubstr("pointnet.color needs points with colour (6 rows), but the data has 3 rows"));
}

}  // namespace
}  // namespace difftop
