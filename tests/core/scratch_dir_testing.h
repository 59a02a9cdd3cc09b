#pragma once
// Test helpers for file I/O tests: a per-test scratch directory and the message of an expected error.

#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

namespace difftop::testing {

/// A fixture whose tests each get an empty directory (removed afterwards).
class ScratchDirTest : public ::testing::Test {
 protected:
  void SetUp() override;
  void TearDown() override;
  /// `name` inside the scratch directory.
  std::string Path(const std::string& name) const;
  /// Names of the files in the scratch directory, sorted.
  std::vector<std::string> Files() const;

 private:
  std::filesystem::path dir_;
};

/// what() of the E that f() throws, or "" if it throws none.
template <class E, class F>
std::string ErrorOf(F f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return "";
}

}  // namespace difftop::testing
