#include "core/checkpoint.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <limits>

#include "core/errors.h"
#include "tests/core/scratch_dir_testing.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

using CheckpointTest = testing::ScratchDirTest;

nn::Sequential<float> Net(Rng* rng, int hidden = 16) {
  return nn::MakeMlp<float>({6, hidden, hidden, 3}, nn::Activation::kMish, true, nn::Activation::kIdentity,
                            rng);
}

template <class F>
std::string ErrorOf(F f) {
  return testing::ErrorOf<DataError>(f);
}

TEST_F(CheckpointTest, RoundTripGivesIdenticalOutputsAndState) {
  Rng rng(1);
  nn::Sequential<float> net = Net(&rng);
  nn::AdamConfig adam_config;
  adam_config.kind = nn::OptimizerKind::kAdamW;
  nn::Adam<float> adam(net.num_parameters(), adam_config);
  nn::Ema<float> ema(net.parameters(), nn::EmaConfig{});
  Eigen::VectorXf grad = Eigen::VectorXf::Random(net.num_parameters());
  for (int i = 0; i < 3; ++i) {
    adam.Step(grad, net.mutable_parameters());
    ema.Update(net.parameters());
  }
  Eigen::MatrixXd stats = Eigen::MatrixXd::Random(6, 20);
  const nn::Normalizer normalizer = nn::Normalizer::FitMinMax(stats);
  const std::string path = Path("ckpt.h5");
  {
    CheckpointWriter w(path);
    w.SetMetadata("policy_kind", "bc");
    w.SetMetadata("config_yaml", "policy:\n  kind: bc\n");
    w.WriteNetwork("actor", net);
    w.WriteAdam("actor", net.parameter_tensors(), adam);
    w.WriteEma("actor", net.parameter_tensors(), ema);
    w.WriteNormalizer("obs", normalizer);
    w.Commit();
  }
  EXPECT_EQ(Files(), std::vector<std::string>{"ckpt.h5"});  // no temporary left behind

  const CheckpointReader r(path);
  EXPECT_EQ(r.GetMetadata("policy_kind"), "bc");
  EXPECT_EQ(r.GetMetadata("config_yaml"), "policy:\n  kind: bc\n");
  EXPECT_EQ(r.ListNetworks(), std::vector<std::string>{"actor"});
  Rng other(2);
  nn::Sequential<float> loaded = Net(&other);
  r.ReadNetwork("actor", &loaded);
  EXPECT_EQ(loaded.parameters(), net.parameters());
  const Eigen::MatrixXf x = Eigen::MatrixXf::Random(6, 4);
  nn::Sequential<float>::Workspace wa, wb;
  EXPECT_EQ(loaded.Forward(x, &wa), net.Forward(x, &wb));
  nn::Adam<float> adam2(net.num_parameters(), adam_config);
  r.ReadAdam("actor", net.parameter_tensors(), &adam2);
  EXPECT_EQ(adam2.step(), 3);
  EXPECT_EQ(adam2.first_moment(), adam.first_moment());
  EXPECT_EQ(adam2.second_moment(), adam.second_moment());
  nn::Ema<float> ema2(Eigen::VectorXf::Zero(net.num_parameters()), nn::EmaConfig{});
  r.ReadEma("actor", net.parameter_tensors(), &ema2);
  EXPECT_EQ(ema2.weights(), ema.weights());
  EXPECT_EQ(ema2.optimization_step(), 3);
  const nn::Normalizer n2 = r.ReadNormalizer("obs");
  EXPECT_EQ(n2.kind(), nn::Normalizer::Kind::kMinMax);
  EXPECT_EQ(n2.scale(), normalizer.scale());
  EXPECT_EQ(n2.offset(), normalizer.offset());
  // A float checkpoint loads into a double network (for solver checks).
  nn::Sequential<double> d =
      nn::MakeMlp<double>({6, 16, 16, 3}, nn::Activation::kMish, true, nn::Activation::kIdentity, &other);
  r.ReadNetwork("actor", &d);
  EXPECT_EQ(d.parameters().cast<float>(), net.parameters());
}

TEST_F(CheckpointTest, TensorsAreTorchShapedRowMajorOnDisk) {
  Rng rng(3);
  nn::Sequential<float> net = Net(&rng);
  const std::string path = Path("ckpt.h5");
  CheckpointWriter w(path);
  w.WriteNetwork("actor", net);
  w.Commit();
  const h5::File f = h5::File::Open(path);
  EXPECT_EQ(f.GetStringAttribute("format"), "difftop-checkpoint");
  EXPECT_EQ(f.GetIntAttribute("format_version"), kCheckpointFormatVersion);
  const h5::Array<float> w0 = f.Read<float>("networks/actor/0.weight", {16, 6});
  const Eigen::Map<const Eigen::MatrixXf> W(net.parameters().data(), 16, 6);
  for (int i = 0; i < 16; ++i) {
    for (int j = 0; j < 6; ++j) EXPECT_EQ(w0.data[i * 6 + j], W(i, j));
  }
  EXPECT_TRUE(f.HasDataset("networks/actor/1.weight"));  // LayerNorm gain
}

TEST_F(CheckpointTest, ShapeMismatchNamesTensorShapesAndCause) {
  Rng rng(4);
  const std::string path = Path("ckpt.h5");
  {
    CheckpointWriter w(path);
    w.WriteNetwork("actor", Net(&rng, 16));
    w.Commit();
  }
  const CheckpointReader r(path);
  nn::Sequential<float> wider = Net(&rng, 32);
  const std::string e = ErrorOf([&] { r.ReadNetwork("actor", &wider); });
  EXPECT_THAT(e, StartsWith(path + ": /networks/actor/0.weight: shape (16, 6) in the checkpoint, but the "
                                   "network expects (32, 6): written with a different config?"));
  nn::Sequential<float> deeper =
      nn::MakeMlp<float>({6, 16, 16, 16, 3}, nn::Activation::kMish, true, nn::Activation::kIdentity, &rng);
  EXPECT_THAT(
      ErrorOf([&] { r.ReadNetwork("actor", &deeper); }),
      HasSubstr(
          "/networks/actor/6.weight: shape (3, 16) in the checkpoint, but the network expects (16, 16)"));
  nn::Sequential<float> shallow =
      nn::MakeMlp<float>({6, 16, 3}, nn::Activation::kMish, true, nn::Activation::kIdentity, &rng);
  EXPECT_THAT(ErrorOf([&] { r.ReadNetwork("actor", &shallow); }),
              HasSubstr("the checkpoint has this tensor but the network does not"));
  nn::Sequential<float> no_ln =
      nn::MakeMlp<float>({6, 16, 16, 3}, nn::Activation::kMish, false, nn::Activation::kIdentity, &rng);
  EXPECT_THAT(ErrorOf([&] { r.ReadNetwork("actor", &no_ln); }),
              HasSubstr("written with a different config?"));
  nn::Sequential<float> any = Net(&rng);
  EXPECT_THAT(ErrorOf([&] { r.ReadNetwork("critic", &any); }),
              HasSubstr("/networks/critic: no such network in the checkpoint (it has: actor); written for "
                        "another policy?"));
  EXPECT_THAT(ErrorOf([&] { r.GetMetadata("policy_kind"); }),
              HasSubstr("/metadata/policy_kind: no such metadata entry (the checkpoint has: none)"));
  EXPECT_THAT(ErrorOf([&] { r.ReadNormalizer("obs"); }), HasSubstr("/normalizers/obs: no such normalizer"));
}

TEST_F(CheckpointTest, VersionAndFormatAreChecked) {
  const std::string newer = Path("newer.h5");
  {
    h5::File f = h5::File::Create(newer);
    f.SetStringAttribute("format", "difftop-checkpoint");
    f.SetIntAttribute("format_version", kCheckpointFormatVersion + 1);
  }
  EXPECT_THAT(
      ErrorOf([&] { CheckpointReader r(newer); }),
      HasSubstr(newer + ": /: checkpoint format version 2, but this build reads version 1: written by a "
                        "newer difftop"));
  const std::string demos = Path("demos.h5");
  h5::File::Create(demos).CreateGroup("data");
  EXPECT_THAT(ErrorOf([&] { CheckpointReader r(demos); }),
              HasSubstr(demos + ": /: not a difftop checkpoint"));
  EXPECT_THAT(ErrorOf([&] { CheckpointReader r(Path("missing.h5")); }), HasSubstr("no such file"));
}

TEST_F(CheckpointTest, SavingIsAtomic) {
  Rng rng(5);
  const std::string path = Path("ckpt.h5");
  nn::Sequential<float> first = Net(&rng), second = Net(&rng);
  {
    CheckpointWriter w(path);
    w.WriteNetwork("actor", first);
    w.Commit();
    EXPECT_THROW(w.Commit(), std::logic_error);
  }
  {
    CheckpointWriter w(path);
    w.WriteNetwork("actor", second);
    // Destroyed without Commit (e.g. an exception while saving): the old checkpoint stays intact.
  }
  EXPECT_EQ(Files(), std::vector<std::string>{"ckpt.h5"});
  nn::Sequential<float> loaded = Net(&rng);
  CheckpointReader(path).ReadNetwork("actor", &loaded);
  EXPECT_EQ(loaded.parameters(), first.parameters());
  {
    CheckpointWriter w(path);
    w.WriteNetwork("actor", second);
    w.Commit();  // replaces
  }
  CheckpointReader(path).ReadNetwork("actor", &loaded);
  EXPECT_EQ(loaded.parameters(), second.parameters());
  EXPECT_THAT(ErrorOf([&] { CheckpointWriter w(Path("no/dir/ckpt.h5")); }), HasSubstr("does not exist"));
}

TEST_F(CheckpointTest, TruncatedCheckpointIsADataError) {
  Rng rng(6);
  const std::string path = Path("ckpt.h5");
  {
    CheckpointWriter w(path);
    w.WriteNetwork("actor", Net(&rng, 64));
    w.Commit();
  }
  std::filesystem::resize_file(path, std::filesystem::file_size(path) * 2 / 3);
  EXPECT_THAT(ErrorOf([&] { CheckpointReader r(path); }), HasSubstr(path + ": /: the file is truncated ("));
  // Without the whole-file digest line (a file from another writer), HDF5's own check names it.
  {
    std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
    const std::string blank(64, '\0');
    f.write(blank.data(), static_cast<std::streamsize>(blank.size()));
  }
  EXPECT_THAT(ErrorOf([&] { CheckpointReader r(path); }), HasSubstr(path + ": /: the file is truncated"));
}

}  // namespace
}  // namespace difftop

namespace difftop {
namespace {

// Issue 13 item 6: NaN weights (a diverged run, flipped bytes that still carry a valid digest) loaded
// silently and every evaluation episode ended with "non-finite action" and exit 0.
TEST_F(CheckpointTest, NonFiniteWeightsAreRefusedNamingTheTensor) {
  Rng rng(5);
  const std::string path = Path("nan.h5");
  nn::Sequential<float> net = Net(&rng);
  const std::vector<nn::ParameterTensor> tensors = net.parameter_tensors();
  const nn::ParameterTensor& bias = tensors[1];  // 0.bias, shape (16)
  (*net.mutable_parameters())[bias.offset + 3] = std::numeric_limits<float>::quiet_NaN();
  {
    CheckpointWriter w(path);
    w.WriteNetwork("actor", net);
    w.Commit();
  }
  nn::Sequential<float> into = Net(&rng);
  EXPECT_EQ(ErrorOf([&] { CheckpointReader(path).ReadNetwork("actor", &into); }),
            path + ": /networks/actor/" + bias.name + ": value 3 (row-major, of shape " +
                nn::ShapeString(bias.shape) +
                ") is nan: a non-finite weight; the checkpoint is damaged or was saved from a diverged run "
                "(retrain it, e.g. with a lower optimizer.lr)");
  // A double too large for a float network is refused too; a double network reads it.
  nn::Sequential<double> wide = nn::MakeMlp<double>({6, 16, 16, 3}, nn::Activation::kMish, true,
                                                    nn::Activation::kIdentity, &rng);
  (*wide.mutable_parameters())[0] = 1e300;
  const std::string big = Path("big.h5");
  {
    CheckpointWriter w(big);
    w.WriteNetwork("actor", wide);
    w.Commit();
  }
  EXPECT_THAT(ErrorOf([&] { CheckpointReader(big).ReadNetwork("actor", &into); }),
              HasSubstr("/networks/actor/" + wide.parameter_tensors()[0].name + ": value 0 (row-major"));
  EXPECT_NO_THROW(CheckpointReader(big).ReadNetwork("actor", &wide));
}

}  // namespace
}  // namespace difftop
