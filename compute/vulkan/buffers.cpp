// Storage buffers of the Vulkan backend: one allocation each; host and
// readback buffers are mapped for the buffer's life.
#include "compute/vulkan/buffers.h"

#include <algorithm>

#include "compute/device_error.h"

namespace keysmith::vk {
namespace {

// The memory type for a buffer of `kind` among the types `allowed` (the
// buffer's memoryTypeBits), or DeviceError.
uint32_t memory_type_for(const Context& context, Memory kind, uint32_t allowed) {
  const VkPhysicalDeviceMemoryProperties& memory = context.memory_properties();
  if (kind == Memory::host) {
    if (!(allowed & (1u << context.memory_type())))
      throw DeviceError("Vulkan: " + context.device_name() +
                        ": storage buffers cannot live in host-visible memory on this device");
    return context.memory_type();
  }
  int best_score = -1;
  uint32_t best = 0;
  for (uint32_t i = 0; i < memory.memoryTypeCount; ++i) {
    if (!(allowed & (1u << i))) continue;
    const VkMemoryPropertyFlags flags = memory.memoryTypes[i].propertyFlags;
    const VkDeviceSize heap = memory.memoryHeaps[memory.memoryTypes[i].heapIndex].size;
    int score = -1;
    if (kind == Memory::readback) {
      // Coherent so that no flush or invalidate is needed; cached so that the
      // host's reads do not cross the bus one uncached load at a time.
      constexpr VkMemoryPropertyFlags kNeeded =
          VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
      if ((flags & kNeeded) != kNeeded) continue;
      score = (flags & VK_MEMORY_PROPERTY_HOST_CACHED_BIT) ? 1 : 0;
    } else {
      // Device-local memory that the host cannot map is the GPU's own (VRAM);
      // a host-visible device-local type may be a 256 MiB BAR window, kept for
      // devices without the former. Among equals, the larger heap.
      if (!(flags & VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT)) continue;
      score = (flags & VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT) ? 0 : 1;
    }
    const VkDeviceSize best_heap = best_score < 0 ? 0 : memory.memoryHeaps[memory.memoryTypes[best].heapIndex].size;
    if (score > best_score || (score == best_score && heap > best_heap)) best_score = score, best = i;
  }
  if (best_score >= 0) return best;
  // No device-local type takes storage buffers (no such device is known):
  // the host type serves, as it does for every other kernel.
  if (kind == Memory::device) return memory_type_for(context, Memory::host, allowed);
  throw DeviceError("Vulkan: " + context.device_name() + ": no host-visible coherent memory takes storage buffers");
}

}  // namespace

Buffer::Buffer(const Context& context, size_t bytes, Memory memory) : device_(context.device()) {
  // 16 bytes: the smallest buffer any binding here needs (one vec4), and a
  // multiple of every alignment the shaders use.
  size_ = std::max<size_t>(16, (bytes + 15) / 16 * 16);
  try {
    VkBufferCreateInfo info{};
    info.sType = VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO;
    info.size = size_;
    info.usage =
        VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;
    info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    check(vkCreateBuffer(device_, &info, nullptr, &buffer_), "vkCreateBuffer");
    VkMemoryRequirements needs;
    vkGetBufferMemoryRequirements(device_, buffer_, &needs);
    VkMemoryAllocateInfo alloc{};
    alloc.sType = VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO;
    alloc.allocationSize = needs.size;
    alloc.memoryTypeIndex = memory_type_for(context, memory, needs.memoryTypeBits);
    check(vkAllocateMemory(device_, &alloc, nullptr, &memory_), "vkAllocateMemory");
    check(vkBindBufferMemory(device_, buffer_, memory_, 0), "vkBindBufferMemory");
    if (memory != Memory::device) check(vkMapMemory(device_, memory_, 0, VK_WHOLE_SIZE, 0, &mapped_), "vkMapMemory");
  } catch (...) {
    release();
    throw;
  }
}

Buffer::~Buffer() { release(); }

void Buffer::release() {
  if (mapped_) vkUnmapMemory(device_, memory_);
  if (buffer_ != VK_NULL_HANDLE) vkDestroyBuffer(device_, buffer_, nullptr);
  if (memory_ != VK_NULL_HANDLE) vkFreeMemory(device_, memory_, nullptr);
  mapped_ = nullptr;
  buffer_ = VK_NULL_HANDLE;
  memory_ = VK_NULL_HANDLE;
}

void copy(VkCommandBuffer cb, const Buffer& from, const Buffer& to, size_t bytes) {
  if (bytes == 0) return;
  const VkBufferCopy region{0, 0, bytes};
  vkCmdCopyBuffer(cb, from.handle(), to.handle(), 1, &region);
}

std::unique_ptr<Buffer> StaticUpload::add(size_t bytes, const std::function<void(void*)>& fill) {
  if (direct_) {
    auto buffer = std::make_unique<Buffer>(context_, bytes, Memory::host);
    fill(buffer->data<void>());
    return buffer;
  }
  auto buffer = std::make_unique<Buffer>(context_, bytes, Memory::device);
  auto staging = std::make_unique<Buffer>(context_, bytes, Memory::host);
  fill(staging->data<void>());
  pending_.push_back({std::move(staging), buffer.get(), bytes});
  return buffer;
}

void StaticUpload::finish() {
  if (pending_.empty()) return;
  // The copies' writes reach the shaders of later submissions through the
  // barrier every chain chunk starts with (full_barrier); the fence wait here
  // only says when the staging buffers may go.
  context_.submit_and_wait([&](VkCommandBuffer cb) {
    for (const Pending& p : pending_) copy(cb, *p.staging, *p.target, p.bytes);
  });
  pending_.clear();
}

}  // namespace keysmith::vk
