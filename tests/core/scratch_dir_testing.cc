#include "tests/core/scratch_dir_testing.h"

#include <unistd.h>

#include <algorithm>

namespace difftop::testing {

void ScratchDirTest::SetUp() {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  dir_ = std::filesystem::temp_directory_path() /
         ("difftop_test_" + std::to_string(::getpid()) + "_" + info->test_suite_name() + "_" + info->name());
  std::filesystem::remove_all(dir_);
  std::filesystem::create_directories(dir_);
}

void ScratchDirTest::TearDown() { std::filesystem::remove_all(dir_); }

std::string ScratchDirTest::Path(const std::string& name) const { return (dir_ / name).string(); }

std::vector<std::string> ScratchDirTest::Files() const {
  std::vector<std::string> out;
  for (const auto& e : std::filesystem::directory_iterator(dir_)) out.push_back(e.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace difftop::testing
