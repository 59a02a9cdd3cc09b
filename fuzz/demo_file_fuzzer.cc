// libFuzzer harness: the bytes of a demonstration file (core/demo_file.h) written to a file and read as
// the commands read one: the summary, then every demonstration with its checksums.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/demo_file.h"
#include "fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = difftop::fuzz::WriteScratchFile("demos.h5", data, size);
  difftop::fuzz::RunExpectingInputErrors([&] {
    const difftop::DemoFileInfo info = difftop::ReadDemoFileInfo(path);
    // A handful of episodes: a damaged count must not make one input run for minutes.
    for (int k = 0; k < std::min(info.num_demos, 4); ++k) difftop::ReadDemoEpisode(path, k);
  });
  difftop::fuzz::RunExpectingInputErrors([&] { difftop::VerifyDemoFile(path); });
  return 0;
}
