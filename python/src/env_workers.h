#pragma once
/// Env threads for the vectorized environment: an EnvWorker owns one Env on its own thread (the Env is
/// constructed, used and destroyed there, as its EGL context requires: envs/env.h) and runs the jobs
/// posted to it, one at a time. No Python here: jobs run without the GIL.
///
///   EnvWorker w(config, options);             // constructs the Env on the worker thread (rethrows)
///   w.Post([&](Env& env) { obs = env.Reset(3); });
///   w.Wait();                                 // until the job ran; rethrows what it threw

#include <condition_variable>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>

#include "envs/env.h"

namespace difftop::python {

class EnvWorker {
 public:
  EnvWorker(const TaskConfig& config, const EnvOptions& options);
  /// Stops the thread (after the job in flight), destroying the Env there.
  ~EnvWorker();
  EnvWorker(const EnvWorker&) = delete;
  EnvWorker& operator=(const EnvWorker&) = delete;

  /// Runs `job` on the worker thread. At most one job at a time: Wait() before posting the next.
  void Post(std::function<void(Env&)> job);
  /// Blocks until the posted job has run; rethrows its exception.
  void Wait();

 private:
  void Loop(TaskConfig config, EnvOptions options);

  std::mutex mutex_;
  std::condition_variable cv_;
  std::function<void(Env&)> job_;
  bool busy_ = true;  // the construction of the Env is the first job
  bool stop_ = false;
  std::exception_ptr error_;
  std::thread thread_;  // last: starts once the members above exist
};

}  // namespace difftop::python
