// Storage buffers of the Vulkan backend: one allocation each, mapped for the
// buffer's life.
#include "compute/vulkan/buffers.h"

#include <algorithm>

#include "compute/device_error.h"

namespace keysmith::vk {

Buffer::Buffer(const Context& context, size_t bytes) : device_(context.device()) {
  // 16 bytes: the smallest buffer any binding here needs (one vec4), and a
  // multiple of every alignment the shaders use.
  const size_t size = std::max<size_t>(16, (bytes + 15) / 16 * 16);
  try {
    VkBufferCreateInfo info{};
    info.sType = VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO;
    info.size = size;
    info.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
    info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    check(vkCreateBuffer(device_, &info, nullptr, &buffer_), "vkCreateBuffer");
    VkMemoryRequirements needs;
    vkGetBufferMemoryRequirements(device_, buffer_, &needs);
    if (!(needs.memoryTypeBits & (1u << context.memory_type())))
      throw DeviceError("Vulkan: " + context.device_name() +
                        ": storage buffers cannot live in host-visible memory on this device");
    VkMemoryAllocateInfo alloc{};
    alloc.sType = VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO;
    alloc.allocationSize = needs.size;
    alloc.memoryTypeIndex = context.memory_type();
    check(vkAllocateMemory(device_, &alloc, nullptr, &memory_), "vkAllocateMemory");
    check(vkBindBufferMemory(device_, buffer_, memory_, 0), "vkBindBufferMemory");
    check(vkMapMemory(device_, memory_, 0, VK_WHOLE_SIZE, 0, &mapped_), "vkMapMemory");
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

}  // namespace keysmith::vk
