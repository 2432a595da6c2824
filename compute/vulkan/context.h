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
  size_t max_buffer_bytes = 0;       // one storage buffer: maxStorageBufferRange, maxMemoryAllocationSize
  size_t memory_bytes = 0;           // all buffers of one dispatch together (half the memory heap)
  size_t device_memory_bytes = 0;    // half the largest device-local heap, for Memory::device buffers
  uint32_t max_groups_x = 0;         // maxComputeWorkGroupCount[0]
  uint32_t max_groups_y = 0;         // maxComputeWorkGroupCount[1]
  uint32_t max_storage_buffers = 0;  // one shader's bindings: maxPerStageDescriptorStorageBuffers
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
  VkQueue queue() const { return queue_; }
  VkCommandPool command_pool() const { return command_pool_; }
  // A host-visible, host-coherent memory type: buffers stay mapped, so upload
  // and download are plain copies (compute/vulkan/buffers.h).
  uint32_t memory_type() const { return memory_type_; }
  const VkPhysicalDeviceMemoryProperties& memory_properties() const { return memory_properties_; }
  // True where memory_type() is device-local and host-cached (lavapipe,
  // integrated GPUs): the shaders can then read and write the mapped buffers
  // at full speed, and staging copies would only double the traffic. False on
  // a discrete GPU, whose device-local memory the host cannot map, or maps
  // only uncached through the PCIe BAR (slow to read back).
  bool unified_memory() const { return unified_memory_; }
  const std::string& device_name() const { return device_name_; }
  const DeviceLimits& limits() const { return limits_; }

  // Records commands through `record` into the one command buffer, submits it
  // and waits for completion. Throws DeviceError on any failure (device lost
  // included).
  void submit_and_wait(const std::function<void(VkCommandBuffer)>& record);

 private:
  void destroy();

  VkPhysicalDeviceMemoryProperties memory_properties_{};
  bool unified_memory_ = false;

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

// A command buffer of the context's pool and its fence, for work that the
// host waits on later (the chains' double-buffered chunks): record between
// begin() and submit(), then wait() before the next begin() or before reading
// what the work wrote. Same threading rule as Context.
class Commands {
 public:
  explicit Commands(Context& context);
  // Waits for work still in flight (a destructor cannot report a failure: a
  // lost device returns at once), so no buffer it uses is freed under it.
  ~Commands();
  Commands(const Commands&) = delete;
  Commands& operator=(const Commands&) = delete;

  // Waits for the previous submission, then starts recording.
  VkCommandBuffer begin();
  // Ends recording and submits; the fence signals when the work is done.
  void submit();
  // Returns once the submitted work is done (at once when none is pending).
  // Throws DeviceError (device lost included).
  void wait();
  bool pending() const { return pending_; }

 private:
  Context& context_;
  VkCommandBuffer command_buffer_ = VK_NULL_HANDLE;
  VkFence fence_ = VK_NULL_HANDLE;
  bool pending_ = false;
};

// A barrier between everything recorded before it and everything after it
// on the queue (earlier submissions included): compute and transfer writes
// and reads, in every order. The chains put one between dependent steps;
// cheap next to the dispatches it separates.
void full_barrier(VkCommandBuffer cb);
// Makes compute and transfer writes visible to the host after the fence.
void host_read_barrier(VkCommandBuffer cb);

}  // namespace keysmith::vk
