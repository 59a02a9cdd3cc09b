#include "python/src/env_workers.h"

#include <utility>

#include "tasks/registry.h"

namespace difftop::python {

EnvWorker::EnvWorker(const TaskConfig& config, const EnvOptions& options)
    : thread_([this, config, options] { Loop(config, options); }) {
  Wait();
}

EnvWorker::~EnvWorker() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

void EnvWorker::Post(std::function<void(Env&)> job) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    job_ = std::move(job);
    busy_ = true;
  }
  cv_.notify_all();
}

void EnvWorker::Wait() {
  std::unique_lock<std::mutex> lock(mutex_);
  cv_.wait(lock, [this] { return !busy_; });
  if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
}

void EnvWorker::Loop(TaskConfig config, EnvOptions options) {
  std::unique_ptr<Env> env;
  std::function<void(Env&)> job;
  std::exception_ptr error;
  try {
    env = std::make_unique<Env>(MakeTask(config), std::move(options));
  } catch (...) {
    error = std::current_exception();
  }
  while (true) {
    std::unique_lock<std::mutex> lock(mutex_);
    error_ = error;
    busy_ = false;
    cv_.notify_all();
    cv_.wait(lock, [this] { return busy_ || stop_; });
    if (stop_) break;
    job = std::move(job_);
    lock.unlock();
    error = nullptr;
    try {
      if (!env) throw std::logic_error("EnvWorker: the environment could not be constructed");
      job(*env);
    } catch (...) {
      error = std::current_exception();
    }
  }
  env.reset();  // on this thread: it may own an EGL context
}

}  // namespace difftop::python
