// libFuzzer harness: the JSON reader (core/json_io.h): one text through ParseJson, the same bytes as a
// JSON Lines file, and a round trip: what DumpJson writes of a parsed value parses back to the same text.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstdio>
#include <optional>
#include <string>

#include "core/json_io.h"
#include "fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::optional<difftop::Json> value;
  difftop::fuzz::RunExpectingInputErrors([&] { value = difftop::ParseJson(text, "fuzz.json"); });
  if (value) {
    // Not inside RunExpectingInputErrors: our own output must always parse (a DataError here is a finding).
    const std::string dumped = difftop::DumpJson(*value);
    const std::string again = difftop::DumpJson(difftop::ParseJson(dumped, "dumped.json"));
    if (again != dumped) {
      std::fprintf(stderr, "round trip changed the text:\n%s\n%s\n", dumped.c_str(), again.c_str());
      std::abort();
    }
  }
  const std::string path = difftop::fuzz::WriteScratchFile("lines.jsonl", data, size);
  difftop::fuzz::RunExpectingInputErrors([&] { difftop::ReadJsonLines(path); });
  return 0;
}
