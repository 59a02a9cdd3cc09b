// Regression tests of the core readers for inputs found by fuzzing and review (fuzz/README.md): each bad
// input gets a located DataError instead of a crash, a sanitizer report or an internal error.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "core/demo_file.h"
#include "core/errors.h"
#include "core/h5.h"
#include "core/paths.h"
#include "tests/core/scratch_dir_testing.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;
using FuzzRegressionTest = testing::ScratchDirTest;

// An input of tests/data/fuzz/<fuzzer>/ (what fuzz_<fuzzer> found, fuzz/README.md).
std::string FuzzInput(const std::string& fuzzer, const std::string& name) {
  return RepoRoot() + "/tests/data/fuzz/" + fuzzer + "/" + name;
}

// A one-episode demo file written by hand, whose obs/agent_pos is `obs_shape` (T = 2 steps).
std::string WriteDemoFileWithObsShape(const std::string& path, const h5::Shape& obs_shape) {
  const h5::File f = h5::File::Create(path);
  const h5::Group data = f.CreateGroup("data");
  data.SetStringAttribute("task", "lift_cube");
  data.SetStringAttribute("env_meta", "name: lift_cube\n");
  data.SetStringAttribute("format", kDemoFormat);
  data.SetIntAttribute("format_version", kDemoFormatVersion);
  data.SetIntAttribute("total", 2);
  data.SetIntAttribute("attempted", 1);
  data.SetIntAttribute("dropped", 0);
  data.SetStringAttribute("obs_keys", "agent_pos");
  data.SetIntAttribute("num_demos", 1);
  const h5::Group g = data.CreateGroup("demo_0");
  g.SetIntAttribute("seed", 0);
  g.SetIntAttribute("success", 1);
  g.SetIntAttribute("num_samples", 2);
  g.SetStringAttribute("mode", "expert");
  g.Write<float>("actions", std::vector<float>(2 * 5, 0.0f), {2, 5});
  g.Write<double>("states", std::vector<double>(2 * 3, 0.0), {2, 3});
  g.Write<float>("rewards", std::vector<float>(2, 0.0f), {2});
  g.Write<uint8_t>("dones", std::vector<uint8_t>{0, 1}, {2});
  g.Write<float>("obs/agent_pos", std::vector<float>(static_cast<std::size_t>(h5::NumElements(obs_shape)), 0.0f),
                 obs_shape);
  f.Close();
  return path;
}

TEST_F(FuzzRegressionTest, AScalarObservationDatasetIsALocatedDataError) {
  // ReadDemoEpisode dropped the step dimension of an obs dataset before checking that it had one: for a
  // scalar dataset that built a shape from the range [begin() + 1, end()) (undefined behaviour).
  const std::string path = WriteDemoFileWithObsShape(Path("scalar_obs.h5"), {});
  const std::string error = testing::ErrorOf<DataError>([&] { ReadDemoEpisode(path, 0); });
  EXPECT_THAT(error, HasSubstr("/data/demo_0/obs/agent_pos: has"));
  EXPECT_THAT(error, HasSubstr("expected 2 steps"));
  // The same file with a proper (T, 6) dataset reads.
  const std::string good = WriteDemoFileWithObsShape(Path("good.h5"), {2, 6});
  EXPECT_EQ(ReadDemoEpisode(good, 0).obs.at("agent_pos").step_shape, (h5::Shape{6}));
}

TEST_F(FuzzRegressionTest, ADemoFileWhoseObjectHeaderClaimsPetabytesIsADataError) {
  // fuzz_demo_file: a size field of an object header changed to 2^56; HDF5 asks malloc for that much
  // while decoding it (under ASan: allocation-size-too-big unless allocator_may_return_null, see
  // scripts/sanitize_config.sh) and fails cleanly when it gets none.
  const std::string path = FuzzInput("demo_file", "hdf5_huge_header_alloc.h5");
  EXPECT_THAT(testing::ErrorOf<DataError>([&] { VerifyDemoFile(path); }), HasSubstr(path + ": "));
}

}  // namespace
}  // namespace difftop
