// libFuzzer harness: the bytes of a policy checkpoint (core/checkpoint.h) written to
// <dir>/checkpoint.h5 and loaded as `difftop eval` loads one (apps/policies.h: PolicyRegistry::Load reads
// the metadata, the stored config, every network and normalizer), after the reader's own listing.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

#include "apps/policies.h"
#include "core/checkpoint.h"
#include "fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string dir = difftop::fuzz::ScratchDir() + "/run";
  std::filesystem::create_directories(dir);
  const std::string path = difftop::fuzz::WriteScratchFile("run/checkpoint.h5", data, size);
  difftop::fuzz::RunExpectingInputErrors([&] {
    const difftop::CheckpointReader reader(path);
    for (const std::string& key : {"policy_kind", "config_yaml"}) {
      if (reader.HasMetadata(key)) reader.GetMetadata(key);
    }
    reader.ListNetworks();
  });
  difftop::fuzz::RunExpectingInputErrors([&] { difftop::Policies().Load(dir); });
  return 0;
}
