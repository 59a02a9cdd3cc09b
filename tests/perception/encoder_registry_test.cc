// The contract every registered encoder meets in every observation mode it supports (as
// tests/tasks/task_contract_test.cc for tasks): output shapes and layout, bit-identical latents for the
// same input and seed, Backward against finite differences in the parameters and every continuous
// input, and its parameters' save / load through core/checkpoint.h. Plus the registry's own invariants,
// the resolution of kind and mode with its errors, the checks of a config built in code, and the
// shipped configs' encoder maps (the YAML schema stays backwards compatible).
#include "perception/encoder_registry.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <set>

#include "core/checkpoint.h"
#include "core/errors.h"
#include "core/paths.h"
#include "tests/perception/encoder_testing.h"

namespace difftop {
namespace {

using testing::Dims;
using testing::ErrorOf;
using ::testing::HasSubstr;
using testing::RandomBatch;
using testing::SmallConfig;

constexpr int kNObs = 2;

// What each observation mode's data carries (core/dataset.h), at finite-difference sizes: rgb with one
// camera at the encoder's size and one that is resized, points with colour rows.
ObsDims ModeDims(const std::string& mode) {
  if (mode == "state") return Dims(3, 4, {}, 0, 0);
  if (mode == "rgb") return Dims(3, 0, {{"front", 11, 11}, {"side", 14, 17}}, 0, 0);
  return Dims(3, 0, {}, 6, 5);
}

// The mode's data, plus the inputs of every other mode where the encoder needs them (the state MLP
// under rgb needs data that also carries privileged state).
ObsDims ContractDims(const EncoderEntry& entry, const std::string& mode) {
  ObsDims dims = ModeDims(mode);
  if (entry.missing_input(dims).empty()) return dims;
  const ObsDims state = ModeDims("state"), rgb = ModeDims("rgb"), points = ModeDims("pointcloud");
  dims.state_dim = state.state_dim;
  if (dims.cameras.empty()) dims.cameras = rgb.cameras;
  dims.point_rows = points.point_rows;
  dims.num_points = points.num_points;
  return dims;
}

struct Case {
  EncoderKind kind;
  std::string mode;
};

std::vector<Case> Cases() {
  std::vector<Case> cases;
  for (const EncoderEntry& e : EncoderRegistry()) {
    for (const std::string& mode : e.modes) cases.push_back({e.kind, mode});
  }
  return cases;
}

class EncoderContract : public ::testing::TestWithParam<Case> {
 protected:
  const EncoderEntry& entry() const { return *FindEncoder(GetParam().kind); }
  const std::string& mode() const { return GetParam().mode; }
  ObsDims dims() const { return ContractDims(entry(), mode()); }
  EncoderConfig config() const {
    EncoderConfig c = SmallConfig();
    c.kind = GetParam().kind;
    return c;
  }
  template <class T>
  std::unique_ptr<Encoder<T>> Make(uint64_t seed) const {
    Rng rng(seed);
    return MakeEncoder<T>(config(), mode(), dims(), kNObs, &rng);
  }
};

TEST_P(EncoderContract, FitsTheDataOfItsMode) {
  ASSERT_EQ(entry().missing_input(dims()), "")
      << "the entry declares mode '" << mode() << "', but no data of that mode can feed it";
  EXPECT_EQ(Make<float>(1)->kind(), GetParam().kind);
}

TEST_P(EncoderContract, OutputsFeaturesThenProprioForEverySample) {
  const auto enc = Make<double>(1);
  EXPECT_EQ(enc->feature_dim(), config().latent_dim);
  EXPECT_EQ(enc->latent_dim(), config().latent_dim + kNObs * dims().proprio_dim);
  EXPECT_EQ(enc->n_obs(), kNObs);
  EXPECT_EQ(enc->dims(), dims());
  Rng rng(2);
  const ObsBatchT<double> obs = RandomBatch(dims(), 3, kNObs, &rng);
  Encoder<double>::Workspace ws;
  Eigen::MatrixXd z;
  enc->Encode(obs, {}, &z, &ws);
  ASSERT_EQ(z.rows(), enc->latent_dim());
  ASSERT_EQ(z.cols(), 3);
  EXPECT_EQ(z.bottomRows(enc->proprio_rows()), obs.proprio);
  EXPECT_TRUE(z.allFinite());
  // The named tensors tile the flat parameter vector.
  nn::Index offset = 0;
  for (const nn::ParameterTensor& t : enc->parameter_tensors()) {
    EXPECT_EQ(t.offset, offset) << t.name;
    offset += t.size();
  }
  EXPECT_EQ(offset, enc->num_parameters());
  EXPECT_GT(enc->num_parameters(), 0);
}

TEST_P(EncoderContract, SameInputAndSeedGiveBitIdenticalLatents) {
  const auto a = Make<float>(3), b = Make<float>(3);
  EXPECT_EQ(a->parameters(), b->parameters());
  EXPECT_NE(Make<float>(4)->parameters(), a->parameters());
  Rng data(5);
  const ObsBatchT<double> obs_d = RandomBatch(dims(), 4, kNObs, &data);
  ObsBatch obs;
  obs.Resize(dims(), 4, kNObs);
  obs.proprio = obs_d.proprio.cast<float>();
  obs.state = obs_d.state.cast<float>();
  obs.points = obs_d.points.cast<float>();
  obs.rgb = obs_d.rgb;
  for (bool training : {false, true}) {
    Encoder<float>::Workspace wa, wb, wc;
    Eigen::MatrixXf za, zb, zc;
    Rng ra(6), rb(6), rc(6);
    a->Encode(obs, {training, &ra}, &za, &wa);
    b->Encode(obs, {training, &rb}, &zb, &wb);
    a->Clone()->Encode(obs, {training, &rc}, &zc, &wc);
    EXPECT_EQ(za, zb) << "training " << training;
    EXPECT_EQ(za, zc) << "clone, training " << training;
    // A second call with the same workspace gives the same bits.
    Rng again(6);
    Eigen::MatrixXf z2;
    a->Encode(obs, {training, &again}, &z2, &wa);
    EXPECT_EQ(z2, za) << "training " << training;
  }
}

TEST_P(EncoderContract, BackwardMatchesFiniteDifferences) {
  for (bool training : {false, true}) {
    auto enc = Make<double>(7);
    // A seeded test point. One where a pre-activation lies within a step of ReLU's kink (Rng(8) puts a
    // PointNet LayerNorm output there) fails any finite-difference check: change the seed, not the
    // tolerance.
    Rng rng(9);
    testing::RandomizeParameters(enc.get(), &rng, 0.3);
    const testing::EncoderFdErrors e =
        testing::CheckEncoderGradients(enc.get(), RandomBatch(dims(), 2, kNObs, &rng), training, 9);
    EXPECT_LT(e.parameters.error, 1e-7) << "training " << training << ": " << e.parameters;
    EXPECT_LT(e.proprio.error, 1e-7) << "training " << training << ": " << e.proprio;
    EXPECT_LT(e.state.error, 1e-7) << "training " << training << ": " << e.state;
    EXPECT_LT(e.points.error, 1e-7) << "training " << training << ": " << e.points;
  }
}

TEST_P(EncoderContract, ParametersRoundTripThroughACheckpoint) {
  const std::string path =
      (std::filesystem::temp_directory_path() /
       ("encoder_contract_" + std::string(EnumName(GetParam().kind)) + "_" + mode() + ".h5"))
          .string();
  const auto saved = Make<float>(10);
  {
    CheckpointWriter w(path);
    w.WriteParameters("encoder", saved->parameter_tensors(), saved->parameters());
    w.Commit();
  }
  // A differently initialized encoder of the same config reads every tensor by name and shape.
  auto loaded = Make<float>(11);
  ASSERT_NE(loaded->parameters(), saved->parameters());
  nn::Vector<float> theta;
  CheckpointReader(path).ReadParameters("encoder", loaded->parameter_tensors(), &theta);
  loaded->set_parameters(theta);
  EXPECT_EQ(loaded->parameters(), saved->parameters());
  // A wider encoder does not read them: the mismatch names a tensor.
  EncoderConfig wider = config();
  wider.latent_dim += 1;
  Rng rng(12);
  const auto other = MakeEncoder<float>(wider, mode(), dims(), kNObs, &rng);
  EXPECT_THAT(ErrorOf<DataError>([&] {
                CheckpointReader(path).ReadParameters("encoder", other->parameter_tensors(), &theta);
              }),
              HasSubstr("in the checkpoint, but the network expects"));
  std::filesystem::remove(path);
}

INSTANTIATE_TEST_SUITE_P(Registry, EncoderContract, ::testing::ValuesIn(Cases()),
                         [](const ::testing::TestParamInfo<Case>& p) {
                           return std::string(EnumName(p.param.kind)) + "_" + p.param.mode;
                         });

TEST(EncoderRegistry, EveryKindHasOneEntryAndEveryModeOneDefault) {
  std::set<EncoderKind> kinds;
  for (const EncoderEntry& e : EncoderRegistry()) {
    EXPECT_NE(e.kind, EncoderKind::kAuto);
    EXPECT_TRUE(kinds.insert(e.kind).second) << EnumName(e.kind) << " is registered twice";
    EXPECT_FALSE(e.modes.empty()) << EnumName(e.kind);
    if (!e.auto_for.empty()) {
      EXPECT_TRUE(e.Supports(e.auto_for)) << EnumName(e.kind);
    }
  }
  for (const std::string& name : EnumNames<EncoderKind>()) {
    const EncoderKind kind = *ParseEnum<EncoderKind>(name);
    if (kind != EncoderKind::kAuto) {
      EXPECT_NE(FindEncoder(kind), nullptr) << name << " has no registry entry";
    }
  }
  EXPECT_EQ(EncoderObservationModes(), (std::vector<std::string>{"state", "rgb", "pointcloud"}));
  for (const std::string& mode : EncoderObservationModes()) {
    int defaults = 0;
    for (const EncoderEntry& e : EncoderRegistry()) defaults += e.auto_for == mode ? 1 : 0;
    EXPECT_EQ(defaults, 1) << mode;
  }
}

TEST(EncoderRegistry, AutoPicksTheModesDefault) {
  const EncoderConfig c = SmallConfig();
  EXPECT_EQ(ResolveEncoder(c, "state", ModeDims("state")).kind, EncoderKind::kState);
  EXPECT_EQ(ResolveEncoder(c, "rgb", ModeDims("rgb")).kind, EncoderKind::kImage);
  EXPECT_EQ(ResolveEncoder(c, "pointcloud", ModeDims("pointcloud")).kind, EncoderKind::kPointNet);
}

TEST(EncoderRegistry, TheStateMlpRunsUnderRgbWhenTheDataAlsoCarriesState) {
  EncoderConfig c = SmallConfig();
  c.kind = EncoderKind::kState;
  ObsDims rgb_with_state = ModeDims("rgb");
  rgb_with_state.state_dim = 2;
  Rng rng(1);
  const auto enc = MakeEncoder<float>(c, "rgb", rgb_with_state, kNObs, &rng);
  EXPECT_EQ(enc->kind(), EncoderKind::kState);
  EXPECT_EQ(enc->network().in_rows(), kNObs * (3 + 2));
  EXPECT_THAT(ErrorOf<ConfigError>([&] { MakeEncoder<float>(c, "rgb", ModeDims("rgb"), kNObs, &rng); }),
              HasSubstr("encoder.kind 'state' needs privileged state (state_dim > 0), which this 'rgb' data "
                        "does not carry (encoders for this data: auto, image"));
}

TEST(EncoderRegistry, ResolutionErrorsNameTheProblem) {
  Rng rng(1);
  EncoderConfig c = SmallConfig();
  c.kind = EncoderKind::kImage;
  EXPECT_THAT(
      ErrorOf<ConfigError>([&] { MakeEncoder<float>(c, "state", ModeDims("state"), 2, &rng); }),
      HasSubstr("encoder: encoder.kind 'image' does not support observation mode 'state' (encoders "
                "for this data: auto, state)"));
  EXPECT_THAT(
      ErrorOf<ConfigError>([&] { MakeEncoder<float>(SmallConfig(), "depth", ModeDims("rgb"), 2, &rng); }),
      HasSubstr("unknown observation mode 'depth' (valid: state, rgb, pointcloud)"));
  c = SmallConfig();
  c.cameras = {"wrist"};
  EXPECT_THAT(
      ErrorOf<ConfigError>([&] { MakeEncoder<float>(c, "rgb", ModeDims("rgb"), 2, &rng); }),
      HasSubstr("encoder.cameras names 'wrist', which the data does not have (cameras: front, side)"));
  EXPECT_THAT(
      ErrorOf<ConfigError>([&] { MakeEncoder<float>(SmallConfig(), "rgb", Dims(3, 0, {}, 0, 0), 2, &rng); }),
      HasSubstr("encoder.kind 'auto' (image) needs at least one camera, which this 'rgb' data does not "
                "carry (encoders for this data: none)"));
  // Errors of a config read from YAML point at its encoder map.
  const EncoderConfig from_yaml =
      LoadYamlString<EncoderConfig>("kind: pointnet\nlatent_dim: 8\n", "bc.yaml", "encoder");
  EXPECT_THAT(ErrorOf<ConfigError>([&] { MakeEncoder<float>(from_yaml, "rgb", ModeDims("rgb"), 2, &rng); }),
              HasSubstr("bc.yaml:1:1: encoder.kind 'pointnet' does not support observation mode 'rgb'"));
}

TEST(EncoderRegistry, ConfigsBuiltInCodeAreChecked) {
  Rng rng(1);
  const ObsDims dims = ModeDims("state");
  EncoderConfig c = SmallConfig();
  c.latent_dim = 0;
  EXPECT_THAT(
      ErrorOf<std::invalid_argument>([&] { MakeEncoder<float>(c, "state", dims, 2, &rng); }),
      HasSubstr("MakeEncoder: invalid config: latent_dim = 0.0 is out of range: expected 1.0 <= latent_dim <= 8192.0"));
  c = SmallConfig();
  c.kind = static_cast<EncoderKind>(17);
  EXPECT_THAT(
      ErrorOf<std::invalid_argument>([&] { MakeEncoder<float>(c, "state", dims, 2, &rng); }),
      HasSubstr("MakeEncoder: invalid config: kind = 17: not a valid value (valid: auto, state, image, "
                "pointnet"));
  c = SmallConfig();
  c.state.activation = nn::Activation::kIdentity;
  EXPECT_THAT(ErrorOf<std::invalid_argument>([&] { MakeEncoder<float>(c, "state", dims, 2, &rng); }),
              HasSubstr("state: activation must be one of relu, elu, mish, tanh"));
  c = SmallConfig();
  c.image.strides = {1};
  EXPECT_THAT(ErrorOf<std::invalid_argument>([&] { MakeEncoder<float>(c, "state", dims, 2, &rng); }),
              HasSubstr("image: kernels and strides need the same, non-zero number of entries"));
  EXPECT_THAT(
      ErrorOf<std::invalid_argument>([&] { MakeEncoder<float>(SmallConfig(), "state", dims, 0, &rng); }),
      HasSubstr("MakeEncoder: n_obs must be >= 1"));
}

TEST(EncoderRegistry, ShippedConfigsEncoderMapsLoadAndRoundTrip) {
  int found = 0;
  for (const std::string dir : {"baselines/configs", "policy/configs"}) {
    for (const auto& file : std::filesystem::directory_iterator(RepoRoot() + "/" + dir)) {
      const std::string path = file.path().string();
      const YAML::Node root = ParseYamlFile(path);
      if (!root["encoder"]) continue;
      ++found;
      const EncoderConfig c = LoadYamlNode<EncoderConfig>(root["encoder"], path, "encoder");
      EXPECT_TRUE(IsValid(c)) << path;
      const EncoderConfig again = LoadYamlString<EncoderConfig>(ToYaml(c), "resolved.yaml", "encoder");
      EXPECT_EQ(ToYaml(again), ToYaml(c)) << path;
    }
  }
  EXPECT_GE(found, 6);
  const EncoderConfig c = LoadYamlString<EncoderConfig>(
      "kind: state\nstate: {hidden_dims: [32], activation: mish, layer_norm: true}\n", "e.yaml", "encoder");
  EXPECT_EQ(c.kind, EncoderKind::kState);
  EXPECT_EQ(c.state.activation, nn::Activation::kMish);
  EXPECT_THAT(
      ErrorOf<ConfigError>([] { LoadYamlString<EncoderConfig>("kind: resnet\n", "e.yaml", "encoder"); }),
      HasSubstr("e.yaml:1:1: 'kind' in encoder = 'resnet': expected kind to be one of: auto, state, image, "
                "pointnet"));
}

}  // namespace
}  // namespace difftop
