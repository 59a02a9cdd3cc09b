#include "tests/apps/main_testing.h"

#include <gtest/gtest.h>

#include "apps/commands.h"

namespace difftop::testing {

int RunMain(std::vector<std::string> args, std::string* err) {
  args.insert(args.begin(), "difftop");
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  ::testing::internal::CaptureStderr();
  const int code = Main(static_cast<int>(argv.size()), argv.data());
  *err = ::testing::internal::GetCapturedStderr();
  return code;
}

}  // namespace difftop::testing
