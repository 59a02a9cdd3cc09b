// libFuzzer harness: a task config's YAML text through the full loader (tasks/registry.h,
// LoadTaskConfigFromString: schema, the class's ranges and parameters, assets, the class's own checks).
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz/fuzz_util.h"
#include "tasks/registry.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string yaml(reinterpret_cast<const char*>(data), size);
  difftop::fuzz::RunExpectingInputErrors([&] { difftop::LoadTaskConfigFromString(yaml, "fuzz_task.yaml"); });
  return 0;
}
