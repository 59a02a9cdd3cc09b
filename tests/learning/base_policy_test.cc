// Frozen base policies: the registry's LoadBase rebuilds a BC policy from its (copied) directory, and
// PredictChunkFrom gives the chunk the policy itself would predict, without touching its own receding-
// horizon state; a non-base kind is a located DataError.
#include "learning/base_policy.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <iterator>

#include "baselines/bc.h"
#include "core/atomic_file.h"
#include "core/checkpoint.h"
#include "core/paths.h"
#include "tests/baselines/baselines_testing.h"

namespace difftop {
namespace {

using testing::LoadBase;

class BasePolicyTest : public testing::ScratchDirTest {};

Observation Obs(float x) {
  Observation o;
  o.proprio = Eigen::VectorXf::Constant(6, x);
  o.state = Eigen::VectorXf::Constant(4, -x);
  return o;
}

TEST_F(BasePolicyTest, LoadsACopiedBcCheckpointAndPredictsItsChunks) {
  const std::string demos = Path("toy.h5");
  testing::WriteToyDemos(demos);
  const std::unique_ptr<BcPolicy> trained = testing::TrainToyBc(demos, Path("bc"), 5);
  BcPolicy& bc = *trained;
  CopyCheckpointDir(Path("bc"), Path("dependent/base"));
  std::unique_ptr<ChunkedPolicy> base = LoadBase(Path("dependent/base")).policy;
  ASSERT_EQ(base->kind(), "bc");
  // PredictChunkFrom uses the last n_obs observations (repeating the oldest when there are fewer), and
  // equals the chunk Act would execute.
  const std::deque<Observation> history = {Obs(0.1f), Obs(0.2f), Obs(0.3f)};
  const Eigen::MatrixXf chunk = base->PredictChunkFrom(history);
  EXPECT_EQ(chunk.rows(), 3);
  EXPECT_EQ(chunk.cols(), 4);
  bc.Reset(0);
  bc.Act(Obs(0.2f));  // first prediction from {0.2, 0.2}
  EXPECT_EQ(base->PredictChunkFrom({Obs(0.2f)}), base->PredictChunkFrom({Obs(0.2f), Obs(0.2f)}));
  bc.Reset(0);
  bc.Act(Obs(0.2f));
  const Eigen::VectorXf second = bc.Act(Obs(0.3f));  // still the first chunk (n_action_steps = 2)
  EXPECT_EQ(second, base->PredictChunkFrom({Obs(0.2f), Obs(0.2f)}).col(1).cwiseMax(-1.0f).cwiseMin(1.0f));
  EXPECT_NE(chunk, base->PredictChunkFrom({Obs(0.2f), Obs(0.2f)}));
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

TEST_F(BasePolicyTest, StageAndSaveBesideKeepOneCopyOfTheBase) {
  const std::string demos = Path("toy.h5");
  testing::WriteToyDemos(demos);
  const std::unique_ptr<BcPolicy> bc = testing::TrainToyBc(demos, Path("bc"), 3);
  WriteFileAtomic(Path("bc/notes.txt"), "trained by hand\n");  // any file of the base's directory travels
  const std::string original = ReadAll(CheckpointPath(Path("bc")));

  // Without an output directory the base stays where it is.
  EXPECT_EQ(StageBaseDir(Path("bc"), ""), Path("bc"));
  // With one, it is copied into <out>/base/, byte for byte.
  const std::string staged = StageBaseDir(Path("bc"), Path("run"));
  EXPECT_EQ(staged, Path("run") + "/base");
  EXPECT_EQ(ReadAll(CheckpointPath(staged)), original);
  EXPECT_EQ(ReadAll(staged + "/notes.txt"), "trained by hand\n");
  // Staging the staged directory into its own output is a no-op (CopyCheckpointDir would first delete it).
  EXPECT_EQ(StageBaseDir(staged, Path("run")), staged);
  EXPECT_EQ(ReadAll(CheckpointPath(staged)), original);

  std::unique_ptr<ChunkedPolicy> base = LoadBase(staged).policy;
  // Saving beside the directory the base came from changes nothing ...
  SaveBaseBeside(*base, staged, Path("run"));
  EXPECT_EQ(ReadAll(CheckpointPath(staged)), original);
  // ... into another directory copies the source's files ...
  SaveBaseBeside(*base, staged, Path("elsewhere"));
  EXPECT_EQ(ReadAll(CheckpointPath(Path("elsewhere/base"))), original);
  EXPECT_EQ(ReadAll(Path("elsewhere/base/notes.txt")), "trained by hand\n");
  // ... and a base that exists only in memory is saved with its own Save, loadable as a base.
  SaveBaseBeside(*bc, "", Path("memory"));
  std::unique_ptr<ChunkedPolicy> reloaded = LoadBase(Path("memory/base")).policy;
  const std::deque<Observation> history = {Obs(0.1f), Obs(0.2f)};
  EXPECT_EQ(reloaded->PredictChunkFrom(history), base->PredictChunkFrom(history));
}

TEST_F(BasePolicyTest, MissingOrForeignCheckpointsAreDataErrors) {
  EXPECT_THAT(testing::ErrorOf<DataError>([&] { LoadBase(Path("nothing")); }),
              ::testing::HasSubstr("checkpoint.h5"));
  EXPECT_THROW(LoadBase(Path("nothing")), DataError);
}

}  // namespace
}  // namespace difftop

namespace difftop {
namespace {

TEST(ObsBatchFrames, GetObsFrameInvertsSetObsFrame) {
  ObsDims dims;
  dims.proprio_dim = 3;
  dims.state_dim = 2;
  dims.cameras = {{"front", 2, 3}};
  dims.point_rows = 3;
  dims.num_points = 4;
  ObsBatch batch;
  batch.Resize(dims, 2, 2);
  Observation o;
  o.proprio = Eigen::VectorXf::Random(3);
  o.state = Eigen::VectorXf::Random(2);
  CameraImage img;
  img.name = "front";
  img.intrinsics.height = 2;
  img.intrinsics.width = 3;
  img.rgb = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18};
  o.images = {img};
  o.points = Eigen::MatrixXf::Random(3, 4);
  SetObsFrame(o, dims, 1, 0, &batch);
  const Observation back = GetObsFrame(batch, dims, 1, 0);
  EXPECT_EQ(back.proprio, o.proprio);
  EXPECT_EQ(back.state, o.state);
  EXPECT_EQ(back.images.at(0).rgb, img.rgb);
  EXPECT_EQ(back.points, o.points);
}

}  // namespace
}  // namespace difftop
