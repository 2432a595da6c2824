// Seconds per stage of a job, in first-use order: what `--report` lists under
// timings and the bench prints per shape. Stages of one batch may run on a
// worker thread beside the next batch's kernels, so adding is thread-safe and
// the stage totals are busy time per thread, not wall time.
#pragma once

#include <chrono>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace keysmith {

using StageTimings = std::vector<std::pair<std::string, double>>;  // stage -> seconds

class StageClock {
 public:
  // Times `fn()` under `stage` and returns its result.
  template <class Fn>
  auto time(const std::string& stage, Fn&& fn) {
    struct Add {
      StageClock& clock;
      const std::string& stage;
      std::chrono::steady_clock::time_point start;
      ~Add() { clock.add(stage, std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count()); }
    } add{*this, stage, std::chrono::steady_clock::now()};
    return fn();
  }

  void add(const std::string& stage, double seconds) {
    const std::lock_guard<std::mutex> lock(mutex_);
    for (auto& [name, total] : timings_)
      if (name == stage) {
        total += seconds;
        return;
      }
    timings_.emplace_back(stage, seconds);
  }

  StageTimings timings() const {
    const std::lock_guard<std::mutex> lock(mutex_);
    return timings_;
  }

 private:
  StageTimings timings_;
  mutable std::mutex mutex_;
};

}  // namespace keysmith
