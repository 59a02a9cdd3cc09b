#pragma once
/// Running a risky call in a child process, so that a library that crashes, hangs or allocates without
/// bound on hostile input takes down only the child.
///
///   SandboxResult r = RunSandboxed([&](std::string* message) { return WalkTheFile(path, message); });
///   if (r.outcome != SandboxResult::kOk) throw DataError(..., r.Describe());
///
/// The child is a fork() of this process: it sees the caller's memory as it was, runs `fn` with its
/// address space limited to what this process maps now plus `limits.extra_memory_bytes` (so a huge
/// malloc fails instead of swapping the machine), no core dumps, and is killed after
/// `limits.timeout_s`. It leaves with _exit (no atexit handlers, no library shutdown), so it must only
/// compute and report: nothing it changes reaches the caller except the message. `fn` returns true for
/// success and may write a message (at most 4 KiB come back) either way. Used by core/h5.cc to walk the
/// structure of an HDF5 file that carries no difftop digest before HDF5 reads it in this process.
///
/// Only the calling thread exists in the child: `fn` must not wait on locks that other threads of the
/// caller may hold (the thread pool's, a logger's). Calls from several threads at once are allowed.

#include <cstddef>
#include <functional>
#include <string>

namespace difftop {

struct SandboxLimits {
  std::size_t extra_memory_bytes = std::size_t{1} << 30;  // on top of the caller's mapped address space
  double timeout_s = 120.0;
};

struct SandboxResult {
  enum Outcome {
    kOk,        // fn returned true
    kFailed,    // fn returned false or threw (message says what)
    kCrashed,   // the child died from a signal (signal says which) or exited without reporting
    kTimedOut,  // the child ran past limits.timeout_s and was killed
  };
  Outcome outcome = kCrashed;
  std::string message;
  int signal = 0;
  /// One line for an error message: "crashed with signal 11 (Segmentation fault)", "did not finish within
  /// 120 s", or the child's message.
  std::string Describe(const SandboxLimits& limits) const;
};

/// Runs `fn` in a forked child under `limits` (see above). Throws std::system_error if the child cannot be
/// started (fork or pipe fails).
SandboxResult RunSandboxed(const std::function<bool(std::string* message)>& fn, const SandboxLimits& limits = {});

}  // namespace difftop
