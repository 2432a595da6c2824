// The Vulkan runtime, part 2: storage buffers. Each buffer lives in the
// context's host-visible coherent memory and stays mapped, so kernels fill
// inputs and read outputs with plain stores and loads (the float conversion of
// STYLE.md's "GPU buffers in float, converted only at upload/download").
#pragma once

#include <cstddef>

#include "compute/vulkan/context.h"

namespace keysmith::vk {

class Buffer {
 public:
  // At least `bytes` (a zero-sized buffer is rounded up: Vulkan has none).
  // Throws DeviceError when the device cannot allocate it.
  Buffer(const Context& context, size_t bytes);
  ~Buffer();
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;

  VkBuffer handle() const { return buffer_; }
  template <class T>
  T* data() const {
    return static_cast<T*>(mapped_);
  }

 private:
  void release();

  VkDevice device_ = VK_NULL_HANDLE;
  VkBuffer buffer_ = VK_NULL_HANDLE;
  VkDeviceMemory memory_ = VK_NULL_HANDLE;
  void* mapped_ = nullptr;
};

}  // namespace keysmith::vk
