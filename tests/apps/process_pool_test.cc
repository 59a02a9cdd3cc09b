// apps/process_pool.h: children run with their output in a log file, report their exit status or signal,
// are stopped on request, and the end of a log is read back as the runner reports it.
#include "apps/process_pool.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>

#include "core/paths.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;

class ProcessPoolTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("difftop_process_pool_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

 private:
  std::filesystem::path dir_;
};

TEST_F(ProcessPoolTest, RunsChildrenWithTheirOutputInALogAndReportsHowTheyEnded) {
  ProcessPool pool;
  const pid_t ok = pool.Start("/bin/sh", {"-c", "echo hello; echo oops >&2"}, Path("ok.log"));
  const pid_t three = pool.Start("/bin/sh", {"-c", "exit 3"}, Path("three.log"));
  EXPECT_EQ(pool.running(), 2);
  std::set<pid_t> ended;
  for (int i = 0; i < 2; ++i) {
    const ProcessPool::Exit e = pool.WaitAny();
    ended.insert(e.pid);
    EXPECT_GE(e.seconds, 0.0);
    if (e.pid == ok) {
      EXPECT_TRUE(ExitedWithZero(e.status));
      EXPECT_EQ(DescribeExit(e.status), "worker exited with status 0");
    } else {
      EXPECT_EQ(e.pid, three);
      EXPECT_FALSE(ExitedWithZero(e.status));
      EXPECT_FALSE(IsInterruption(e.status));
      EXPECT_EQ(DescribeExit(e.status), "worker exited with status 3");
    }
  }
  EXPECT_EQ(ended, (std::set<pid_t>{ok, three}));
  EXPECT_EQ(pool.running(), 0);
  EXPECT_EQ(ReadFile(Path("ok.log")), "hello\noops\n");
}

TEST_F(ProcessPoolTest, SignalsAndFailedExecsAreReported) {
  ProcessPool pool;
  pool.Start("/bin/sh", {"-c", "kill -TERM $$"}, Path("term.log"));
  const ProcessPool::Exit term = pool.WaitAny();
  EXPECT_TRUE(IsInterruption(term.status));
  EXPECT_THAT(DescribeExit(term.status), HasSubstr("worker killed by signal 15 ("));
  pool.Start("/bin/sh", {"-c", "kill -SEGV $$"}, Path("segv.log"));
  const ProcessPool::Exit segv = pool.WaitAny();
  EXPECT_FALSE(IsInterruption(segv.status));
  EXPECT_THAT(DescribeExit(segv.status), HasSubstr("worker killed by signal 11 ("));
  pool.Start(Path("no_such_program"), {}, Path("exec.log"));
  const ProcessPool::Exit exec = pool.WaitAny();
  EXPECT_EQ(DescribeExit(exec.status), "worker exited with status 127");
  EXPECT_THAT(ReadFile(Path("exec.log")), HasSubstr("exec of the difftop executable failed"));
}

TEST_F(ProcessPoolTest, StopAllEndsRunningChildren) {
  ProcessPool pool;
  pool.Start("/bin/sleep", {"60"}, Path("a.log"));
  pool.Start("/bin/sleep", {"60"}, Path("b.log"));
  pool.StopAll();
  EXPECT_EQ(pool.running(), 0);
}

TEST_F(ProcessPoolTest, LogTailKeepsTheLastNonEmptyLinesAndTheLastProgressRedraw) {
  std::ofstream(Path("log")) << "first\nsecond\r\nepoch 1\repoch 2\n\nlast\n";
  EXPECT_EQ(LogTail(Path("log"), 2), "epoch 2\nlast");
  EXPECT_EQ(LogTail(Path("log"), 10), "first\nsecond\nepoch 2\nlast");
  EXPECT_EQ(LogTail(Path("missing"), 3), "");
}

}  // namespace
}  // namespace difftop
