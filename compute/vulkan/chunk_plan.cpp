// Chunk planning of the Vulkan backend (see chunk_plan.h).
#include "compute/vulkan/chunk_plan.h"

#include <algorithm>

#include "compute/device_error.h"

namespace keysmith::vk {
namespace {

// How many of `shapes` fit in one chunk of `items` items; 0 when none does.
size_t shapes_that_fit(const std::vector<BufferSize>& buffers, size_t items, size_t shapes, const ChunkLimits& limits) {
  size_t fit = std::min(shapes, limits.max_shapes);
  size_t shared = 0, per_shape = 0;
  for (const BufferSize& b : buffers) {
    const size_t one = b.bytes(items, 1);
    if (one > limits.max_buffer_bytes) return 0;
    if (b.per_shape) {
      if (one > 0) fit = std::min(fit, limits.max_buffer_bytes / one);
      per_shape += one;
    } else {
      shared += one;
    }
  }
  if (shared > limits.memory_bytes) return 0;
  if (per_shape > 0) fit = std::min(fit, (limits.memory_bytes - shared) / per_shape);
  return fit;
}

}  // namespace

ChunkPlan plan_chunks(const std::vector<BufferSize>& buffers, size_t items, size_t shapes, const ChunkLimits& limits,
                      bool items_splittable) {
  if (!items_splittable && items > limits.max_items)
    throw DeviceError(std::to_string(items) + " items exceed the device's " + std::to_string(limits.max_items) +
                      " workgroups per dispatch");
  ChunkPlan plan{std::min(items, limits.max_items), 0};
  plan.shapes = shapes_that_fit(buffers, plan.items, shapes, limits);
  if (plan.shapes == 0 && items_splittable) {
    // The fit only shrinks as the item count grows: bisect for the most items
    // that still take one shape.
    size_t lo = 0, hi = plan.items;
    while (lo < hi) {
      const size_t mid = lo + (hi - lo + 1) / 2;
      if (shapes_that_fit(buffers, mid, shapes, limits) > 0)
        lo = mid;
      else
        hi = mid - 1;
    }
    plan.items = lo;
    plan.shapes = lo > 0 ? shapes_that_fit(buffers, lo, shapes, limits) : 0;
  }
  if (plan.shapes == 0) {
    const size_t smallest_items = items_splittable ? 1 : items;
    size_t largest = 0, total = 0;
    for (const BufferSize& b : buffers) {
      largest = std::max(largest, b.bytes(smallest_items, 1));
      total += b.bytes(smallest_items, 1);
    }
    throw DeviceError("one shape needs a " + std::to_string(largest) + "-byte buffer and " + std::to_string(total) +
                      " bytes in all; the device allows " + std::to_string(limits.max_buffer_bytes) +
                      " bytes per storage buffer and " + std::to_string(limits.memory_bytes) + " in all");
  }
  return plan;
}

}  // namespace keysmith::vk
