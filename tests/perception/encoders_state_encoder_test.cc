// The state MLP (perception/encoders/state_encoder.h): Backward against finite differences for every
// activation (with and without LayerNorm), in its parameters, proprio and state.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/errors.h"
#include "perception/encoders/state_encoder.h"
#include "tests/perception/encoder_testing.h"

namespace difftop {
namespace {

using testing::Dims;
using testing::ErrorOf;

TEST(StateEncoder, BackwardMatchesFiniteDifferences) {
  const ObsDims dims = Dims(3, 2, {}, 0, 0);
  for (const nn::Activation act : {nn::Activation::kReLU, nn::Activation::kELU, nn::Activation::kTanh}) {
    EncoderConfig c = testing::SmallConfig();
    c.state.activation = act;
    c.state.layer_norm = act == nn::Activation::kELU;
    Rng rng(3);
    auto enc = MakeEncoder<double>(c, "state", dims, 2, &rng);
    testing::RandomizeParameters(enc.get(), &rng);
    const testing::EncoderFdErrors e =
        testing::CheckEncoderGradients(enc.get(), testing::RandomBatch(dims, 3, 2, &rng), false, 11);
    EXPECT_LT(e.parameters.error, 1e-7) << EnumName(act) << ": " << e.parameters;
    EXPECT_LT(e.proprio.error, 1e-7) << EnumName(act) << ": " << e.proprio;
    EXPECT_LT(e.state.error, 1e-7) << EnumName(act) << ": " << e.state;
  }
}

TEST(StateEncoder, NeedsPrivilegedState) {
  EncoderConfig c;
  Rng rng(1);
  EXPECT_THAT(ErrorOf<ConfigError>([&] { StateEncoder<float>(c, Dims(3, 0, {}, 3, 4), 2, &rng); }),
              ::testing::HasSubstr("encoder: the state encoder needs privileged state (state_dim > 0)"));
}

}  // namespace
}  // namespace difftop
