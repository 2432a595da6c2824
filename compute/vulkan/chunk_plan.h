// How one kernel call's batch is cut into dispatches that fit the device: a
// batch may hold more shapes than one storage buffer takes (lavapipe allows
// 128 MiB per buffer), so the backend streams it in chunks of shapes and, for
// the per-triangle kernels, of triangles. Plain arithmetic, no Vulkan.
#pragma once

#include <cstddef>
#include <vector>

namespace keysmith::vk {

// The size of one buffer of a kernel as a function of the chunk: `fixed` +
// `per_item` bytes for each item (triangle, vertex, region) of the chunk,
// times the chunk's shape count when `per_shape`.
struct BufferSize {
  size_t fixed = 0;
  size_t per_item = 0;
  bool per_shape = false;
  size_t bytes(size_t items, size_t shapes) const { return (fixed + per_item * items) * (per_shape ? shapes : 1); }
};

struct ChunkLimits {
  size_t max_buffer_bytes = 0;  // any one buffer
  size_t memory_bytes = 0;      // all buffers of a chunk together
  size_t max_items = 0;         // one dispatch's items (workgroup count limit)
  size_t max_shapes = 0;        // one dispatch's shapes (workgroup count limit in y)
};

struct ChunkPlan {
  size_t items = 0;   // items per chunk
  size_t shapes = 0;  // shapes per chunk
};

// The largest chunks that fit `limits`: all `items` in one chunk with as many
// of the `shapes` as fit, or, when not even one shape fits and
// `items_splittable`, the most items for which at least one shape fits.
// `items` and `shapes` are at least 1. Throws DeviceError naming the sizes
// when no chunk fits.
ChunkPlan plan_chunks(const std::vector<BufferSize>& buffers, size_t items, size_t shapes, const ChunkLimits& limits,
                      bool items_splittable);

}  // namespace keysmith::vk
