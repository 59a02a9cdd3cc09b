#include "core/sandbox.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <exception>
#include <new>
#include <system_error>

namespace difftop {
namespace {

constexpr std::size_t kMaxMessage = 4096;

// The address space this process maps now (the first field of /proc/self/statm, in pages); 0 if unknown.
std::size_t MappedBytes() {
  std::FILE* f = std::fopen("/proc/self/statm", "r");
  if (f == nullptr) return 0;
  unsigned long long pages = 0;
  const int read = std::fscanf(f, "%llu", &pages);
  std::fclose(f);
  if (read != 1) return 0;
  return static_cast<std::size_t>(pages) * static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
}

void WriteAll(int fd, const char* data, std::size_t size) {
  while (size > 0) {
    const ssize_t n = write(fd, data, size);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return;
    data += n;
    size -= static_cast<std::size_t>(n);
  }
}

// In the child: limit it, run fn, report "<0|1><message>" on `fd`, leave with _exit.
[[noreturn]] void RunChild(const std::function<bool(std::string*)>& fn, const SandboxLimits& limits, int fd) {
  const rlimit no_core{0, 0};
  setrlimit(RLIMIT_CORE, &no_core);
  const std::size_t mapped = MappedBytes();
  if (mapped > 0) {
    const rlim_t cap = static_cast<rlim_t>(mapped + limits.extra_memory_bytes);
    const rlimit as{cap, cap};
    setrlimit(RLIMIT_AS, &as);
  }
  std::string message;
  bool ok = false;
  try {
    ok = fn(&message);
  } catch (const std::bad_alloc&) {
    message = "ran out of memory (limited to " + std::to_string(limits.extra_memory_bytes >> 20) + " MiB)";
  } catch (const std::exception& e) {
    message = e.what();
  } catch (...) {
    message = "an unknown exception";
  }
  std::string report = (ok ? "0" : "1") + message.substr(0, kMaxMessage);
  WriteAll(fd, report.data(), report.size());
  close(fd);
  _exit(0);
}

// Reads the child's report until EOF or the deadline; false if the deadline passed first.
bool ReadReport(int fd, double timeout_s, std::string* report) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  char buffer[1024];
  while (true) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) return false;
    pollfd p{fd, POLLIN, 0};
    const int ready = poll(&p, 1, static_cast<int>(std::min<long long>(left.count(), 1000)));
    if (ready < 0 && errno == EINTR) continue;
    if (ready <= 0) continue;
    const ssize_t n = read(fd, buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return true;  // EOF (or an error: treated as the end of the report)
    if (report->size() < kMaxMessage + 1) report->append(buffer, static_cast<std::size_t>(n));
  }
}

int WaitFor(pid_t pid) {
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  return status;
}

}  // namespace

std::string SandboxResult::Describe(const SandboxLimits& limits) const {
  switch (outcome) {
    case kOk:
    case kFailed:
      return message;
    case kTimedOut:
    {
      char seconds[32];
      std::snprintf(seconds, sizeof seconds, "%g", limits.timeout_s);
      return std::string("did not finish within ") + seconds + " s";
    }
    case kCrashed:
      if (signal != 0) return "crashed with signal " + std::to_string(signal) + " (" + strsignal(signal) + ")";
      return "ended without reporting a result" + (message.empty() ? std::string() : ": " + message);
  }
  return message;
}

SandboxResult RunSandboxed(const std::function<bool(std::string* message)>& fn, const SandboxLimits& limits) {
  int fds[2];
  if (pipe2(fds, O_CLOEXEC) != 0) throw std::system_error(errno, std::generic_category(), "RunSandboxed: pipe");
  std::fflush(nullptr);  // nothing buffered is written twice
  const pid_t pid = fork();
  if (pid < 0) {
    const int err = errno;
    close(fds[0]);
    close(fds[1]);
    throw std::system_error(err, std::generic_category(), "RunSandboxed: fork");
  }
  if (pid == 0) {
    close(fds[0]);
    RunChild(fn, limits, fds[1]);
  }
  close(fds[1]);
  std::string report;
  const bool finished = ReadReport(fds[0], limits.timeout_s, &report);
  close(fds[0]);
  if (!finished) kill(pid, SIGKILL);
  const int status = WaitFor(pid);
  SandboxResult result;
  if (!finished) {
    result.outcome = SandboxResult::kTimedOut;
  } else if (WIFSIGNALED(status)) {
    result.outcome = SandboxResult::kCrashed;
    result.signal = WTERMSIG(status);
  } else if (report.empty() || WEXITSTATUS(status) != 0) {
    result.outcome = SandboxResult::kCrashed;
    result.message = "exit status " + std::to_string(WEXITSTATUS(status));
  } else {
    result.outcome = report[0] == '0' ? SandboxResult::kOk : SandboxResult::kFailed;
    result.message = report.substr(1);
  }
  return result;
}

}  // namespace difftop
