// libFuzzer harness: the YAML of one policy through the registry's config check (learning/registry.h,
// PolicyEntry::resolve_config, which loads and checks the whole config: what `difftop train` and a suite's
// complete check reject). The first line of
// the input names the policy kind ("bc", "difftop", ...); the rest is its config file.
#include <cstddef>
#include <cstdint>
#include <string>

#include "apps/policies.h"
#include "fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string input(reinterpret_cast<const char*>(data), size);
  const std::size_t eol = input.find('\n');
  if (eol == std::string::npos) return 0;
  const difftop::PolicyEntry* entry = difftop::Policies().Find(input.substr(0, eol));
  if (entry == nullptr) return 0;
  const std::string body = input.substr(eol + 1);
  const std::string path = difftop::fuzz::WriteScratchFile(
      "policy.yaml", reinterpret_cast<const uint8_t*>(body.data()), body.size());
  difftop::fuzz::RunExpectingInputErrors([&] { entry->resolve_config(difftop::Policies(), path, {}); });
  return 0;
}
