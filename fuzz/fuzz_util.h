#pragma once
/// Shared pieces of the libFuzzer harnesses (fuzz/README.md).
///
/// A harness feeds the input to one reader and calls RunExpectingInputErrors around it: the reader's
/// documented rejections (difftop::ConfigError, difftop::DataError) are expected outcomes; any other
/// exception escapes and libFuzzer reports it as a crash (an internal error such as "map::at" or
/// std::bad_alloc is a finding: bad input must get a located ConfigError or DataError).

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>

namespace difftop::fuzz {

/// A private directory for this process's temporary files (created on first use, removed at exit).
const std::string& ScratchDir();

/// Writes `size` bytes to <ScratchDir()>/<name> (replacing it) and returns the path.
std::string WriteScratchFile(const std::string& name, const uint8_t* data, std::size_t size);

/// Runs `body`, swallowing difftop::InputError (ConfigError, DataError) and nothing else.
void RunExpectingInputErrors(const std::function<void()>& body);

}  // namespace difftop::fuzz
