#include "core/parallel.h"

#include <sched.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <exception>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace difftop {
namespace {

// A pool of workers sharing one job at a time. A job is a task function and an atomic counter of the next
// task; every participant (the workers and the caller) takes tasks until none is left.
class Pool {
 public:
  explicit Pool(int workers) {
    for (int i = 0; i < workers; ++i) threads_.emplace_back([this] { WorkerLoop(); });
  }
  ~Pool() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    wake_.notify_all();
    for (std::thread& t : threads_) t.join();
  }
  int size() const { return static_cast<int>(threads_.size()) + 1; }

  void Run(int64_t num_tasks, TaskRef task) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      task_ = &task;
      num_tasks_ = num_tasks;
      next_.store(0);
      error_ = nullptr;
      active_ = static_cast<int>(threads_.size());
      ++generation_;
    }
    wake_.notify_all();
    TakeTasks();
    std::unique_lock<std::mutex> lock(mu_);
    done_.wait(lock, [this] { return active_ == 0; });
    task_ = nullptr;
    if (error_) std::rethrow_exception(error_);
  }

 private:
  void TakeTasks() {
    for (int64_t t = next_.fetch_add(1); t < num_tasks_; t = next_.fetch_add(1)) {
      try {
        (*task_)(t);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mu_);
        if (!error_) error_ = std::current_exception();
      }
    }
  }

  void WorkerLoop() {
    uint64_t seen = 0;
    while (true) {
      {
        std::unique_lock<std::mutex> lock(mu_);
        wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
        if (stop_) return;
        seen = generation_;
      }
      TakeTasks();
      std::lock_guard<std::mutex> lock(mu_);
      if (--active_ == 0) done_.notify_one();
    }
  }

  std::vector<std::thread> threads_;
  std::mutex mu_;
  std::condition_variable wake_, done_;
  const TaskRef* task_ = nullptr;
  int64_t num_tasks_ = 0;
  std::atomic<int64_t> next_{0};
  std::exception_ptr error_;
  int active_ = 0;
  uint64_t generation_ = 0;
  bool stop_ = false;
};

std::atomic<int> g_threads{1};
std::mutex g_pool_mu;  // one ParallelFor at a time; guards g_pool
std::unique_ptr<Pool> g_pool;
thread_local bool t_inside = false;

}  // namespace

int AvailableCores() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof(set), &set) == 0) return std::max(1, CPU_COUNT(&set));
  return std::max(1u, std::thread::hardware_concurrency());
}

void SetComputeThreads(int threads) {
  if (threads < 1 || threads > 64) {
    throw std::invalid_argument("SetComputeThreads: threads must be in [1, 64], got " + std::to_string(threads));
  }
  g_threads.store(threads);
}

int ComputeThreads() { return g_threads.load(); }

void ParallelFor(int64_t num_tasks, TaskRef task) {
  const int threads = ComputeThreads();
  if (num_tasks <= 1 || threads <= 1 || t_inside) {
    for (int64_t t = 0; t < num_tasks; ++t) task(t);
    return;
  }
  std::lock_guard<std::mutex> lock(g_pool_mu);
  if (!g_pool || g_pool->size() != threads) {
    g_pool.reset();
    g_pool = std::make_unique<Pool>(threads - 1);
  }
  t_inside = true;
  struct Reset {
    ~Reset() { t_inside = false; }
  } reset;
  // Pool threads run tasks with t_inside set too, so nested calls stay on their thread.
  auto marked = [&task](int64_t t) {
    const bool was = t_inside;
    t_inside = true;
    task(t);
    t_inside = was;
  };
  g_pool->Run(num_tasks, TaskRef(marked));
}

}  // namespace difftop
