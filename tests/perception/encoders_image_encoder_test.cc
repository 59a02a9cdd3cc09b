// The DrQ / TD-MPC CNN (perception/encoders/image_encoder.h): Backward against finite differences with
// resizing and random shifts, its default architecture, the resize and the random-shift augmentation,
// and the errors of its construction.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/errors.h"
#include "perception/encoders/image_encoder.h"
#include "tests/perception/encoder_testing.h"

namespace difftop {
namespace {

using testing::Dims;
using testing::ErrorOf;
using ::testing::HasSubstr;
using testing::RandomBatch;
using testing::SmallConfig;
using Mat = Eigen::MatrixXd;

TEST(ImageEncoder, BackwardMatchesFiniteDifferencesWithResizeAndShift) {
  // Camera "front" at the encoder's size, "side" larger (resized); two frames each.
  const ObsDims dims = Dims(2, 0, {{"front", 11, 11}, {"side", 14, 17}}, 0, 0);
  for (bool training : {false, true}) {
    for (bool trunk : {false, true}) {
      EncoderConfig c = SmallConfig();
      c.image.layer_norm = c.image.tanh = trunk;
      Rng rng(5);
      auto enc = MakeEncoder<double>(c, "rgb", dims, 2, &rng);
      testing::RandomizeParameters(enc.get(), &rng, 0.3);
      const testing::EncoderFdErrors e =
          testing::CheckEncoderGradients(enc.get(), RandomBatch(dims, 2, 2, &rng), training, 17);
      EXPECT_LT(e.parameters.error, 1e-7) << training << trunk << ": " << e.parameters;
      EXPECT_LT(e.proprio.error, 1e-7) << e.proprio;
    }
  }
}

TEST(ImageEncoder, DefaultIsDrqsFourLayersOf32Channels) {
  const ObsDims dims = Dims(6, 0, {{"front", 84, 84}}, 0, 0);
  EncoderConfig c;
  c.latent_dim = 50;
  Rng rng(1);
  auto enc = MakeEncoder<float>(c, "rgb", dims, 2, &rng);
  EXPECT_EQ(enc->kind(), EncoderKind::kImage);
  EXPECT_EQ(enc->network().Summary(),
            "0: Conv2d 42336 -> 53792 (1760 parameters)\n1: relu 53792 -> 53792 (0 parameters)\n"
            "2: Conv2d 53792 -> 48672 (9248 parameters)\n3: relu 48672 -> 48672 (0 parameters)\n"
            "4: Conv2d 48672 -> 43808 (9248 parameters)\n5: relu 43808 -> 43808 (0 parameters)\n"
            "6: Conv2d 43808 -> 39200 (9248 parameters)\n7: relu 39200 -> 39200 (0 parameters)\n"
            "8: Linear 39200 -> 50 (1960050 parameters)\n9: LayerNorm 50 -> 50 (100 parameters)\n"
            "10: tanh 50 -> 50 (0 parameters)\n");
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

TEST(ImageEncoder, ConstructionErrorsNameTheProblem) {
  const ObsDims rgb = Dims(3, 0, {{"front", 11, 11}}, 0, 0);
  Rng rng(1);
  EncoderConfig c = SmallConfig();
  c.image.image_size = 8;
  c.image.kernels = {5, 5};
  EXPECT_THAT(ErrorOf<ConfigError>([&] { MakeEncoder<float>(c, "rgb", rgb, 2, &rng); }),
              HasSubstr("conv layer 1 (kernel 5) does not fit its 2 x 2 input"));
  EXPECT_THAT(
      ErrorOf<ConfigError>([&] { ImageEncoder<float>(SmallConfig(), Dims(3, 0, {}, 0, 0), 2, &rng); }),
      HasSubstr("the image encoder needs at least one camera"));
}

}  // namespace
}  // namespace difftop
