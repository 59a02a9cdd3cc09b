// RunSandboxed: the child's result, message, crash, hang and memory limit come back as outcomes, and the
// child's changes never reach the caller.
#include "core/sandbox.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <thread>
#include <vector>

#include "core/sanitizers.h"

namespace difftop {
namespace {

using ::testing::HasSubstr;

TEST(SandboxTest, ReportsSuccessAndTheChildsMessage) {
  const SandboxResult r = RunSandboxed([](std::string* message) {
    *message = "walked 12 objects";
    return true;
  });
  EXPECT_EQ(r.outcome, SandboxResult::kOk);
  EXPECT_EQ(r.message, "walked 12 objects");
}

TEST(SandboxTest, ReportsFailureAndExceptionsWithTheirMessage) {
  const SandboxResult failed = RunSandboxed([](std::string* message) {
    *message = "/data@format: cannot read the attribute";
    return false;
  });
  EXPECT_EQ(failed.outcome, SandboxResult::kFailed);
  EXPECT_EQ(failed.Describe({}), "/data@format: cannot read the attribute");
  const SandboxResult threw = RunSandboxed([](std::string*) -> bool { throw std::runtime_error("bad header"); });
  EXPECT_EQ(threw.outcome, SandboxResult::kFailed);
  EXPECT_EQ(threw.message, "bad header");
}

// Under AddressSanitizer the child's SIGSEGV is caught by ASan's own handler (which reports it and exits
// with status 1) and ASan's allocator aborts instead of throwing std::bad_alloc under RLIMIT_AS, so the
// two tests of those outcomes describe the plain build only (scripts/sanitize.sh lists the reports such
// children write as contained).
#ifdef DIFFTOP_ASAN
#define SKIP_UNDER_ASAN() GTEST_SKIP() << "ASan handles SIGSEGV and out-of-memory itself"
#else
#define SKIP_UNDER_ASAN() (void)0
#endif

TEST(SandboxTest, AChildThatCrashesIsReportedWithItsSignal) {
  SKIP_UNDER_ASAN();
  const SandboxResult r = RunSandboxed([](std::string*) -> bool {
    std::raise(SIGSEGV);
    return true;
  });
  EXPECT_EQ(r.outcome, SandboxResult::kCrashed);
  EXPECT_EQ(r.signal, SIGSEGV);
  EXPECT_THAT(r.Describe({}), HasSubstr("crashed with signal 11"));
  const SandboxResult aborted = RunSandboxed([](std::string*) -> bool { std::abort(); });
  EXPECT_EQ(aborted.outcome, SandboxResult::kCrashed);
  EXPECT_EQ(aborted.signal, SIGABRT);
}

TEST(SandboxTest, AChildThatHangsIsKilledAtTheTimeout) {
  SandboxLimits limits;
  limits.timeout_s = 0.3;
  const auto start = std::chrono::steady_clock::now();
  const SandboxResult r = RunSandboxed(
      [](std::string*) {
        std::this_thread::sleep_for(std::chrono::seconds(30));
        return true;
      },
      limits);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(r.outcome, SandboxResult::kTimedOut);
  EXPECT_LT(seconds, 20.0);  // killed, not waited for
  EXPECT_EQ(r.Describe(limits), "did not finish within 0.3 s");
}

TEST(SandboxTest, AnAllocationOverTheMemoryLimitFailsInTheChild) {
  SKIP_UNDER_ASAN();
  SandboxLimits limits;
  limits.extra_memory_bytes = std::size_t{256} << 20;
  const SandboxResult r = RunSandboxed(
      [](std::string*) {
        std::vector<char> big(std::size_t{2} << 30);  // 2 GiB: over the limit, so operator new throws
        return big.data() != nullptr;
      },
      limits);
  EXPECT_EQ(r.outcome, SandboxResult::kFailed);
  EXPECT_THAT(r.message, HasSubstr("ran out of memory (limited to 256 MiB)"));
  // malloc returns null rather than throwing: the child sees it.
  const SandboxResult m = RunSandboxed(
      [](std::string* message) {
        void* p = std::malloc(std::size_t{2} << 30);
        *message = p == nullptr ? "null" : "allocated";
        std::free(p);
        return p == nullptr;
      },
      limits);
  EXPECT_EQ(m.outcome, SandboxResult::kOk);
  EXPECT_EQ(m.message, "null");
}

TEST(SandboxTest, TheChildsChangesStayInTheChildAndLongMessagesAreCut) {
  int value = 1;
  const SandboxResult r = RunSandboxed([&](std::string* message) {
    value = 2;
    *message = std::string(10000, 'x');
    return true;
  });
  EXPECT_EQ(value, 1);
  EXPECT_EQ(r.outcome, SandboxResult::kOk);
  EXPECT_EQ(r.message.size(), 4096u);
}

TEST(SandboxTest, WorksFromSeveralThreadsAtOnce) {
  std::vector<std::thread> threads;
  std::vector<int> ok(4, 0);
  for (int i = 0; i < 4; ++i) {
    threads.emplace_back([&, i] {
      const SandboxResult r = RunSandboxed([i](std::string* message) {
        *message = std::to_string(i);
        return true;
      });
      ok[i] = r.outcome == SandboxResult::kOk && r.message == std::to_string(i);
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(ok, std::vector<int>(4, 1));
}

}  // namespace
}  // namespace difftop
