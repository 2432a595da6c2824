// A parallel loop over a persistent pool of worker threads (one fewer than
// the hardware threads; the calling thread works too): [0, n) is split into
// contiguous chunks, each chunk runs on exactly one thread, so bodies that
// write only their own index need no locking and results do not depend on
// the thread count. The workers live for the process, so per-thread scratch
// (thread_local) survives from one loop to the next, and a loop costs a wake-up
// instead of a thread start. A loop started from inside a loop body runs
// serially on that thread. $KEYSMITH_THREADS (or set_threads) sets the
// thread count, never more than max_threads(): the machine may be shared,
// and a count taken unchecked from the environment can fill its process
// table.
#pragma once

#include <algorithm>
#include <cerrno>
#include <condition_variable>
#include <cstdlib>
#include <functional>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

namespace keysmith {

// The most threads a pool starts: this many per hardware thread. More buys
// nothing on compute-bound loops; the command line refuses a larger
// --threads or $KEYSMITH_THREADS as a usage error, and the pool caps any
// other request here.
inline constexpr long kMaxThreadsPerCore = 4;
inline long hardware_threads() { return static_cast<long>(std::max(1u, std::thread::hardware_concurrency())); }
inline long max_threads() { return kMaxThreadsPerCore * hardware_threads(); }

// $KEYSMITH_THREADS as a thread count: a whole number from 1 to
// max_threads(), else nothing (unset, or not such a number).
inline std::optional<long> environment_threads() {
  const char* env = std::getenv("KEYSMITH_THREADS");
  if (!env || !*env) return std::nullopt;
  char* end = nullptr;
  errno = 0;
  const long value = std::strtol(env, &end, 10);
  if (errno != 0 || *end != '\0' || value < 1 || value > max_threads()) return std::nullopt;
  return value;
}

class ThreadPool {
 public:
  static ThreadPool& instance() {
    static ThreadPool pool;
    return pool;
  }
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  // Threads the loops use (workers and the caller).
  long threads() const { return static_cast<long>(workers_.size()) + 1; }

  // Uses `count` threads from now on (at least 1; 0: one per hardware thread,
  // the default, or $KEYSMITH_THREADS when set). Not while a loop runs.
  void set_threads(long count) {
    const std::lock_guard<std::mutex> one_loop(loop_mutex_);
    stop_workers();
    start_workers(count);
  }

  // Runs chunk(c) for c in [0, chunks) on the workers and the calling thread;
  // returns when every chunk is done. One loop at a time: a second caller
  // waits for the first. An exception in a chunk is rethrown here.
  void run(long chunks, const std::function<void(long)>& chunk) {
    if (chunks <= 0) return;
    if (inside_ || workers_.empty() || chunks == 1) {
      for (long c = 0; c < chunks; ++c) chunk(c);
      return;
    }
    const std::lock_guard<std::mutex> one_loop(loop_mutex_);
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      chunk_ = &chunk;
      next_ = 0;
      chunks_ = chunks;
      pending_ = chunks;
      error_ = nullptr;
      ++generation_;
    }
    wake_.notify_all();
    work();
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [&] { return pending_ == 0; });
    chunk_ = nullptr;
    if (error_) std::rethrow_exception(error_);
  }

 private:
  ThreadPool() { start_workers(0); }
  ~ThreadPool() { stop_workers(); }

  void start_workers(long count) {
    if (count <= 0) count = environment_threads().value_or(hardware_threads());
    count = std::min(count, max_threads());
    stop_ = false;
    for (long t = 1; t < count; ++t) workers_.emplace_back([this] { worker(); });
  }
  void stop_workers() {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    for (auto& w : workers_) w.join();
    workers_.clear();
  }

  // Takes chunks until none is left.
  void work() {
    const bool was_inside = inside_;
    inside_ = true;
    for (;;) {
      long c;
      const std::function<void(long)>* chunk;
      {
        const std::lock_guard<std::mutex> lock(mutex_);
        if (!chunk_ || next_ >= chunks_) break;
        c = next_++;
        chunk = chunk_;
      }
      try {
        (*chunk)(c);
      } catch (...) {
        const std::lock_guard<std::mutex> lock(mutex_);
        if (!error_) error_ = std::current_exception();
      }
      const std::lock_guard<std::mutex> lock(mutex_);
      if (--pending_ == 0) done_.notify_all();
    }
    inside_ = was_inside;
  }

  void worker() {
    unsigned long seen = 0;
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
        if (stop_) return;
        seen = generation_;
      }
      work();
    }
  }

  std::vector<std::thread> workers_;
  std::mutex loop_mutex_, mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(long)>* chunk_ = nullptr;
  long next_ = 0, chunks_ = 0, pending_ = 0;
  unsigned long generation_ = 0;
  std::exception_ptr error_;
  bool stop_ = false;
  static inline thread_local bool inside_ = false;
};

// body(i) for i in [0, n), in at most one contiguous chunk per thread of
// at least `min_chunk` indices.
template <class Body>
void parallel_for(long n, Body&& body, long min_chunk = 256) {
  ThreadPool& pool = ThreadPool::instance();
  const long chunks = std::min(pool.threads(), (n + std::max(1L, min_chunk) - 1) / std::max(1L, min_chunk));
  if (chunks <= 1) {
    for (long i = 0; i < n; ++i) body(i);
    return;
  }
  const long size = (n + chunks - 1) / chunks;
  pool.run(chunks, [&](long c) {
    const long begin = c * size, end = std::min(n, begin + size);
    for (long i = begin; i < end; ++i) body(i);
  });
}

}  // namespace keysmith
