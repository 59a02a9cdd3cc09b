// Regression tests of the core readers for inputs found by fuzzing and review (fuzz/README.md): each bad
// input gets a located DataError instead of a crash, a sanitizer report or an internal error.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "core/checkpoint.h"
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
  // scripts/sanitize_config.sh) and fails cleanly when it gets none. (The file has variable-length strings
  // and no digest, so the reader now stops at /data@format before HDF5 reaches that header.)
  const std::string path = FuzzInput("demo_file", "hdf5_huge_header_alloc.h5");
  EXPECT_THAT(testing::ErrorOf<DataError>([&] { VerifyDemoFile(path); }), HasSubstr(path + ": "));
}

// ---- Inputs on which HDF5 1.10 itself broke (fuzz/hdf5_findings/README.md): reading a variable-length
// string from a damaged global heap, it memcpy'd 2^54 bytes, crashed in H5C_protect or looped forever in
// H5HG__protect. None of these files has a whole-file digest, so their variable-length strings are now
// refused from their type (core/h5.h) before HDF5 reads the heap: a DataError in milliseconds.

std::string VariableLengthRefusal(const std::string& path, const std::string& object) {
  return path + ": " + object + ": attribute is a variable-length string and the file has no difftop digest";
}

TEST_F(FuzzRegressionTest, DemoFilesWithADamagedGlobalHeapAreRefusedBeforeHdf5ReadsIt) {
  // fuzz_demo_file: /data@format of a file whose global heap object length is corrupt (ASan: memcpy-param-
  // overlap of 0x7200000000000d bytes in H5HG_read), and one whose heap collection made H5HG__protect hang.
  for (const char* name : {"vlen_attribute_global_heap.h5", "vlen_attribute_global_heap_hang.h5"}) {
    const std::string path = FuzzInput("demo_file", name);
    EXPECT_THAT(testing::ErrorOf<DataError>([&] { ReadDemoFileInfo(path); }),
                HasSubstr(VariableLengthRefusal(path, "/data@format")));
    EXPECT_THAT(testing::ErrorOf<DataError>([&] { VerifyDemoFile(path); }),
                HasSubstr(VariableLengthRefusal(path, "/data@format")));
  }
}

TEST_F(FuzzRegressionTest, CheckpointsWithADamagedGlobalHeapAreRefusedBeforeHdf5ReadsIt) {
  // fuzz_checkpoint: the format attribute and a /metadata/<key> text dataset read from corrupt heaps
  // (H5HG_read memcpy), a SEGV in H5C_protect loading a heap collection, a hang in H5HG__protect.
  for (const char* name : {"vlen_attribute_global_heap.h5", "vlen_dataset_global_heap.h5",
                           "global_heap_segv.h5", "global_heap_hang.h5"}) {
    const std::string path = FuzzInput("checkpoint", name);
    EXPECT_THAT(testing::ErrorOf<DataError>([&] { CheckpointReader{path}; }),
                HasSubstr(VariableLengthRefusal(path, "/@format")))
        << name;
  }
}

// ---- Inputs on which HDF5 1.10's object-header readers misbehave in any file without a digest
// (fuzz/hdf5_findings/README.md). File::Open now reads such a file's structure in a sandboxed child first
// (core/sandbox.h), so what would take this process down takes down only the child.

std::string FindingInput(const std::string& name) { return RepoRoot() + "/fuzz/hdf5_findings/" + name; }

TEST_F(FuzzRegressionTest, ADemoFileWhoseObjectHeaderAsksForGigabytesIsRefusedBySandboxedReading) {
  // A file as difftop writes it now (fixed-length strings) with its digest line blanked and one object
  // header's size damaged: listing /data made HDF5 malloc 4,294,967,240 bytes (fuzz_demo_file). The child's
  // memory limit makes that allocation fail there; the reader says so instead of HDF5 allocating it here.
  const std::string path = FindingInput("demo_header_alloc_4gib.h5");
  for (const std::string& error : {testing::ErrorOf<DataError>([&] { VerifyDemoFile(path); }),
                                   testing::ErrorOf<DataError>([&] { ReadDemoFileInfo(path); })}) {
    EXPECT_THAT(error, HasSubstr(path + ": /: HDF5 cannot read this file's structure safely"));
    EXPECT_THAT(error, HasSubstr("ran out of its 1024 MiB"));
    EXPECT_THAT(error, HasSubstr("memory allocation failed"));
  }
}

TEST_F(FuzzRegressionTest, ADemoFileWithADamagedAttributeMessageIsALocatedDataError) {
  // HDF5 read 8 bytes past a buffer decoding this attribute message (ASan, in H5Aexists from our
  // HasAttribute). In a build without ASan the over-read is silent, so the sandboxed walk passes and the
  // reader refuses the damaged attribute name itself; under ASan the child dies and the walk refuses it.
  const std::string path = FindingInput("demo_attribute_message_overflow.h5");
  EXPECT_THAT(testing::ErrorOf<DataError>([&] { VerifyDemoFile(path); }), HasSubstr(path + ": /"));
}

TEST_F(FuzzRegressionTest, TheDemoFileOnWhichHdf5AllocatedOver2GibIsRefusedFirst) {
  // fuzz/hdf5_findings/demo_header_alloc_over_2gib.h5 (kept there: the allocation is HDF5's and stays
  // reachable, see its README): listing /data made HDF5 allocate over 2 GiB for a damaged object header.
  // The reader now stops at /data@format, before it lists /data.
  const std::string path = RepoRoot() + "/fuzz/hdf5_findings/demo_header_alloc_over_2gib.h5";
  EXPECT_THAT(testing::ErrorOf<DataError>([&] { VerifyDemoFile(path); }),
              HasSubstr(VariableLengthRefusal(path, "/data@format")));
}

}  // namespace
}  // namespace difftop
