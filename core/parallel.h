#pragma once
/// The compute threads of one process: a small pool that runs a fixed set of independent tasks.
///
///   SetComputeThreads(2);                       // once, from --threads (apps/), before any math
///   ParallelFor(NumChunks(B, 32), [&](int64_t t) { ... columns ChunkBegin(t, 32) .. ChunkEnd(t, B, 32) ... });
///
/// Determinism: the caller splits the work into tasks whose number and boundaries do not depend on the
/// thread count (NumChunks with a fixed chunk size), every task writes only its own outputs (partial sums go
/// to one buffer per task, added afterwards in task order), and ParallelFor only decides which thread runs
/// which task. A result is then bit-identical for 1, 2 or 64 threads. Tasks must not draw random numbers
/// from a shared Rng: draw in the calling thread, before or after.
///
/// Threads: ComputeThreads() - 1 pool threads plus the calling thread, started on the first ParallelFor
/// with more than one thread and kept (they sleep between calls). ParallelFor is not reentrant: a task
/// that calls ParallelFor runs the inner loop on its own thread, sequentially. Calls from different
/// threads are serialized. A task's exception is rethrown by ParallelFor (the first one; the other tasks
/// still run to the end).

#include <cstdint>
#include <type_traits>
#include <utility>

namespace difftop {

/// The CPUs this process may run on (its affinity mask; at least 1).
int AvailableCores();

/// Sets the number of threads ParallelFor uses (1..64; throws std::invalid_argument otherwise). Default 1.
void SetComputeThreads(int threads);
int ComputeThreads();

/// A non-owning reference to a callable void(int64_t) (no allocation, unlike std::function; the layers
/// call ParallelFor in loops that must not allocate).
class TaskRef {
 public:
  template <class F, class = std::enable_if_t<!std::is_same_v<std::decay_t<F>, TaskRef>>>
  TaskRef(F&& f)  // NOLINT(google-explicit-constructor): built implicitly from a lambda at the call
      : object_(const_cast<void*>(static_cast<const void*>(&f))),
        call_([](void* o, int64_t t) { (*static_cast<std::remove_reference_t<F>*>(o))(t); }) {}
  void operator()(int64_t t) const { call_(object_, t); }

 private:
  void* object_;
  void (*call_)(void*, int64_t);
};

/// Runs task(t) for every t in [0, num_tasks), each exactly once, on up to ComputeThreads() threads; returns
/// when all have finished. With one thread (or one task) it is a plain loop on the calling thread.
void ParallelFor(int64_t num_tasks, TaskRef task);

/// Fixed chunking of n items into chunks of `chunk` (the last one may be shorter).
inline int64_t NumChunks(int64_t n, int64_t chunk) { return n <= 0 ? 0 : (n + chunk - 1) / chunk; }
inline int64_t ChunkBegin(int64_t t, int64_t chunk) { return t * chunk; }
inline int64_t ChunkEnd(int64_t t, int64_t n, int64_t chunk) { return t * chunk + chunk < n ? t * chunk + chunk : n; }

}  // namespace difftop
