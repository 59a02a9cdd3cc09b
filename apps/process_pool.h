#pragma once
/// The benchmark runner's worker processes (apps/runner.h): child processes started by fork + exec, each
/// with its stdout and stderr in a log file and stdin from /dev/null, which die with the parent
/// (PR_SET_PDEATHSIG), so an interrupted run leaves no process behind.
///
///   ProcessPool pool;
///   const pid_t pid = pool.Start("/usr/bin/difftop", {"bench-cell", "--out", out, "--cell", id}, log);
///   const ProcessPool::Exit done = pool.WaitAny();     // blocks until one child ends
///   if (!ExitedWithZero(done.status)) std::cerr << DescribeExit(done.status) << "\n";
///
/// The pool knows processes, not jobs: callers map the pid that Start returns to their job.
/// Thread-safety: none; Start forks, so use it from a single-threaded process. The destructor stops the
/// children that are still running (SIGTERM, then waits for them).

#include <sys/types.h>

#include <chrono>
#include <string>
#include <vector>

namespace difftop {

class ProcessPool {
 public:
  /// A child that ended: its pid, its wait status (waitpid) and its wall time since Start.
  struct Exit {
    pid_t pid = 0;
    int status = 0;
    double seconds = 0.0;
  };

  ProcessPool() = default;
  ProcessPool(const ProcessPool&) = delete;
  ProcessPool& operator=(const ProcessPool&) = delete;
  ~ProcessPool();

  /// Starts `executable args...` with stdout and stderr truncated into `log_path`. Throws
  /// std::runtime_error when fork fails; a failed exec shows as exit status 127 with a line in the log.
  pid_t Start(const std::string& executable, const std::vector<std::string>& args,
              const std::string& log_path);
  /// Children started and not yet returned by WaitAny.
  int running() const { return static_cast<int>(children_.size()); }
  /// Waits (polling every 20 ms) until one of the running children ends and returns it. Precondition:
  /// running() > 0.
  Exit WaitAny();
  /// Sends SIGTERM to every running child and waits for each.
  void StopAll();

 private:
  struct Child {
    pid_t pid;
    std::chrono::steady_clock::time_point start;
  };
  std::vector<Child> children_;
};

/// "worker exited with status 3", "worker killed by signal 11 (Segmentation fault)".
std::string DescribeExit(int status);
/// The child exited normally with status 0.
bool ExitedWithZero(int status);
/// The child was stopped by SIGINT, SIGTERM or SIGHUP (someone interrupted the run).
bool IsInterruption(int status);
/// The last `lines` non-empty lines of the log file at `path` (what a crashed worker printed last; the
/// last carriage-return segment of a progress line); "" when the file cannot be read.
std::string LogTail(const std::string& path, int lines);

}  // namespace difftop
