// The Vulkan runtime, part 2: storage buffers. A host buffer lives in the
// context's host-visible coherent memory and stays mapped, so kernels fill
// inputs and read outputs with plain stores and loads (buffers hold floats,
// converted from and to the host's doubles only at upload and download). A
// device buffer lives in device-local memory, which on a discrete GPU the host
// cannot map: it is filled and read through host buffers with vkCmdCopyBuffer
// (StaticUpload below for data uploaded once; the chains stage their own
// per-call data).
#pragma once

#include <cstddef>
#include <functional>
#include <memory>
#include <vector>

#include "compute/vulkan/context.h"

namespace keysmith::vk {

enum class Memory {
  host,      // Context::memory_type(): mapped; device-local too where the device has such memory
  readback,  // host-visible, coherent, host-cached where offered: mapped, fast for the host to read
  device,    // device-local, not mapped: what the shaders read fastest on a discrete GPU
};

class Buffer {
 public:
  // At least `bytes` (a zero-sized buffer is rounded up: Vulkan has none).
  // Every buffer may be a storage buffer and the source or destination of a
  // copy. Throws DeviceError when the device cannot allocate it.
  Buffer(const Context& context, size_t bytes, Memory memory = Memory::host);
  ~Buffer();
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;

  VkBuffer handle() const { return buffer_; }
  size_t size() const { return size_; }
  // Null for a device buffer.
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
  size_t size_ = 0;
};

// Records a copy of the first `bytes` of `from` into `to`.
void copy(VkCommandBuffer cb, const Buffer& from, const Buffer& to, size_t bytes);

// Data uploaded once (a chain's static data) into buffers the shaders read
// from device-local memory. `direct`: the buffers are host buffers filled in
// place, right where host-visible memory is device-local (lavapipe,
// integrated GPUs); otherwise device buffers, each filled through a host
// staging buffer, all copies in one submission by finish(), which also frees
// the staging memory.
class StaticUpload {
 public:
  StaticUpload(Context& context, bool direct) : context_(context), direct_(direct) {}

  // A buffer of `bytes` whose contents `fill` writes at the pointer it gets
  // (`bytes` writable bytes), valid once finish() has returned.
  std::unique_ptr<Buffer> add(size_t bytes, const std::function<void(void*)>& fill);
  void finish();

 private:
  struct Pending {
    std::unique_ptr<Buffer> staging;
    const Buffer* target;
    size_t bytes;
  };
  Context& context_;
  bool direct_;
  std::vector<Pending> pending_;
};

}  // namespace keysmith::vk
