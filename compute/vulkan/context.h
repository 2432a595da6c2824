// The Vulkan runtime of the compute backend, part 1: instance, device
// selection, logical device, queue and command submission (one free function or
// class per setup step, as vk-bootstrap). Only compute/vulkan/*.cpp include
// this header; everything else sees compute/vulkan/vulkan_backend.h.
#pragma once

#include <vulkan/vulkan.h>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>

namespace keysmith::vk {

// Throws DeviceError "Vulkan <what> failed: <VkResult name>" unless result is
// VK_SUCCESS.
void check(VkResult result, const char* what);

// What a kernel may ask of the chosen device.
struct DeviceLimits {
  size_t max_buffer_bytes = 0;  // one storage buffer: maxStorageBufferRange, maxMemoryAllocationSize
  size_t memory_bytes = 0;      // all buffers of one dispatch together (half the memory heap)
  uint32_t max_groups_x = 0;    // maxComputeWorkGroupCount[0]
  uint32_t max_groups_y = 0;    // maxComputeWorkGroupCount[1]
};

// An instance and one logical device with a compute queue. Not thread-safe:
// one backend is driven from one thread at a time.
class Context {
 public:
  // `wanted` selects the device: a decimal index into the devices the loader
  // lists, or a case-insensitive substring of the device name; empty takes the
  // first usable one, discrete GPUs before integrated ones before the rest
  // (CPU drivers such as lavapipe). `origin` says where `wanted` came from, for
  // the error message. Throws DeviceError listing every device seen and why it
  // was rejected when no device fits.
  // `gpu_only` passes over CPU drivers unless `wanted` names one.
  Context(const std::string& wanted, const std::string& origin, bool gpu_only = false);
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  VkDevice device() const { return device_; }
  // A host-visible, host-coherent memory type: buffers stay mapped, so upload
  // and download are plain copies (compute/vulkan/buffers.h).
  uint32_t memory_type() const { return memory_type_; }
  const std::string& device_name() const { return device_name_; }
  const DeviceLimits& limits() const { return limits_; }

  // Records commands through `record` into the one command buffer, submits it
  // and waits for completion. Throws DeviceError on any failure (device lost
  // included).
  void submit_and_wait(const std::function<void(VkCommandBuffer)>& record);

 private:
  void destroy();

  VkInstance instance_ = VK_NULL_HANDLE;
  VkDevice device_ = VK_NULL_HANDLE;
  VkQueue queue_ = VK_NULL_HANDLE;
  VkCommandPool command_pool_ = VK_NULL_HANDLE;
  VkCommandBuffer command_buffer_ = VK_NULL_HANDLE;
  VkFence fence_ = VK_NULL_HANDLE;
  uint32_t memory_type_ = 0;
  std::string device_name_;
  DeviceLimits limits_;
};

}  // namespace keysmith::vk
