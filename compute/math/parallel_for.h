// A minimal parallel loop for the CPU reference: splits [0, n) into one
// contiguous chunk per hardware thread. Each index is handled by exactly one
// thread, so kernels that write only their own index need no locking, and
// results do not depend on the thread count.
#pragma once

#include <algorithm>
#include <thread>
#include <vector>

namespace keysmith {

template <class Body>
void parallel_for(long n, Body&& body, long min_chunk = 256) {
  const long hw = std::max(1u, std::thread::hardware_concurrency());
  const long threads = std::min(hw, (n + min_chunk - 1) / std::max(1L, min_chunk));
  if (threads <= 1) {
    for (long i = 0; i < n; ++i) body(i);
    return;
  }
  std::vector<std::thread> pool;
  const long chunk = (n + threads - 1) / threads;
  for (long t = 0; t < threads; ++t) {
    const long begin = t * chunk, end = std::min(n, begin + chunk);
    if (begin >= end) break;
    pool.emplace_back([begin, end, &body] {
      for (long i = begin; i < end; ++i) body(i);
    });
  }
  for (auto& th : pool) th.join();
}

}  // namespace keysmith
