// Instance, device selection, logical device and submission of the Vulkan
// backend. Every VkResult is checked; failures become DeviceError with the
// call that failed and the result's name, never an abort.
#include "compute/vulkan/context.h"

#include <dlfcn.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "compute/device_error.h"

namespace keysmith::vk {
namespace {

// The name of a VkResult, with what it means where that is not obvious.
std::string result_name(VkResult result) {
  struct Name {
    VkResult result;
    const char* name;
  };
  static constexpr Name kNames[] = {
      {VK_NOT_READY, "VK_NOT_READY"},
      {VK_TIMEOUT, "VK_TIMEOUT"},
      {VK_INCOMPLETE, "VK_INCOMPLETE"},
      {VK_ERROR_OUT_OF_HOST_MEMORY, "VK_ERROR_OUT_OF_HOST_MEMORY (out of host memory)"},
      {VK_ERROR_OUT_OF_DEVICE_MEMORY, "VK_ERROR_OUT_OF_DEVICE_MEMORY (out of device memory)"},
      {VK_ERROR_INITIALIZATION_FAILED, "VK_ERROR_INITIALIZATION_FAILED"},
      {VK_ERROR_DEVICE_LOST, "VK_ERROR_DEVICE_LOST (the device was lost: driver reset or hang)"},
      {VK_ERROR_MEMORY_MAP_FAILED, "VK_ERROR_MEMORY_MAP_FAILED"},
      {VK_ERROR_LAYER_NOT_PRESENT, "VK_ERROR_LAYER_NOT_PRESENT"},
      {VK_ERROR_EXTENSION_NOT_PRESENT, "VK_ERROR_EXTENSION_NOT_PRESENT"},
      {VK_ERROR_FEATURE_NOT_PRESENT, "VK_ERROR_FEATURE_NOT_PRESENT"},
      {VK_ERROR_INCOMPATIBLE_DRIVER, "VK_ERROR_INCOMPATIBLE_DRIVER (no compatible Vulkan driver)"},
      {VK_ERROR_TOO_MANY_OBJECTS, "VK_ERROR_TOO_MANY_OBJECTS"},
      {VK_ERROR_FRAGMENTED_POOL, "VK_ERROR_FRAGMENTED_POOL"},
      {VK_ERROR_OUT_OF_POOL_MEMORY, "VK_ERROR_OUT_OF_POOL_MEMORY"},
      {VK_ERROR_UNKNOWN, "VK_ERROR_UNKNOWN"},
  };
  for (const Name& n : kNames)
    if (n.result == result) return n.name;
  return "VkResult " + std::to_string(static_cast<int>(result));
}

std::string lowercase(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// Device types in order of preference when no device is named: discrete,
// integrated, virtual, then CPU drivers (lavapipe), which are correct but slow.
struct DeviceType {
  VkPhysicalDeviceType type;
  const char* name;
};
constexpr DeviceType kDeviceTypes[] = {{VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU, "discrete GPU"},
                                       {VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU, "integrated GPU"},
                                       {VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU, "virtual GPU"},
                                       {VK_PHYSICAL_DEVICE_TYPE_CPU, "CPU"}};
constexpr int kOtherRank = 4;

int type_rank(VkPhysicalDeviceType type) {
  for (int r = 0; r < kOtherRank; ++r)
    if (kDeviceTypes[r].type == type) return r;
  return kOtherRank;
}
const char* type_name(VkPhysicalDeviceType type) {
  const int r = type_rank(type);
  return r < kOtherRank ? kDeviceTypes[r].name : "other";
}

bool has_extension(const std::vector<VkExtensionProperties>& extensions, const char* name) {
  return std::any_of(extensions.begin(), extensions.end(),
                     [&](const VkExtensionProperties& e) { return std::strcmp(e.extensionName, name) == 0; });
}

// One physical device as the loader reports it, with what the backend would
// use on it, or why it cannot.
struct Candidate {
  VkPhysicalDevice handle = VK_NULL_HANDLE;
  std::string name;
  VkPhysicalDeviceType type = VK_PHYSICAL_DEVICE_TYPE_OTHER;
  uint32_t api_version = 0;
  uint32_t queue_family = 0;
  uint32_t memory_type = 0;
  VkPhysicalDeviceMemoryProperties memory{};
  DeviceLimits limits;
  std::string rejected;  // empty when usable
};

// Host-visible, coherent memory, so buffers stay mapped and need no staging
// copies. Device-local host-visible memory is taken first where its heap is
// large (unified memory, resizable BAR; a 256 MiB BAR window is not), then
// host-cached memory, which reads back fastest.
bool choose_memory_type(const VkPhysicalDeviceMemoryProperties& memory, uint32_t& chosen) {
  constexpr VkMemoryPropertyFlags kNeeded = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
  constexpr VkDeviceSize kLargeHeap = VkDeviceSize{1} << 30;
  int best_score = -1;
  for (uint32_t i = 0; i < memory.memoryTypeCount; ++i) {
    const VkMemoryPropertyFlags flags = memory.memoryTypes[i].propertyFlags;
    if ((flags & kNeeded) != kNeeded) continue;
    const VkDeviceSize heap = memory.memoryHeaps[memory.memoryTypes[i].heapIndex].size;
    int score = 0;
    if ((flags & VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT) && heap >= kLargeHeap) score += 2;
    if (flags & VK_MEMORY_PROPERTY_HOST_CACHED_BIT) score += 1;
    if (score > best_score) best_score = score, chosen = i;
  }
  return best_score >= 0;
}

Candidate inspect(VkPhysicalDevice handle) {
  Candidate c;
  c.handle = handle;
  VkPhysicalDeviceMaintenance3Properties maintenance3{};
  maintenance3.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_MAINTENANCE_3_PROPERTIES;
  VkPhysicalDeviceProperties2 properties{};
  properties.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2;
  VkPhysicalDeviceProperties& p = properties.properties;
  vkGetPhysicalDeviceProperties(handle, &p);
  c.name = p.deviceName;
  c.type = p.deviceType;
  c.api_version = p.apiVersion;
  // The shaders are SPIR-V 1.3 (Vulkan 1.1), and the allocation limit below is
  // a Vulkan 1.1 property.
  if (VK_API_VERSION_MAJOR(p.apiVersion) == 1 && VK_API_VERSION_MINOR(p.apiVersion) < 1) {
    c.rejected = "supports Vulkan 1.0 only, 1.1 is needed";
    return c;
  }
  properties.pNext = &maintenance3;
  vkGetPhysicalDeviceProperties2(handle, &properties);

  uint32_t family_count = 0;
  vkGetPhysicalDeviceQueueFamilyProperties(handle, &family_count, nullptr);
  std::vector<VkQueueFamilyProperties> families(family_count);
  vkGetPhysicalDeviceQueueFamilyProperties(handle, &family_count, families.data());
  const auto compute = std::find_if(families.begin(), families.end(), [](const VkQueueFamilyProperties& f) {
    return (f.queueFlags & VK_QUEUE_COMPUTE_BIT) && f.queueCount > 0;
  });
  if (compute == families.end()) {
    c.rejected = "has no compute queue";
    return c;
  }
  c.queue_family = static_cast<uint32_t>(compute - families.begin());

  VkPhysicalDeviceMemoryProperties& memory = c.memory;
  vkGetPhysicalDeviceMemoryProperties(handle, &memory);
  if (!choose_memory_type(memory, c.memory_type)) {
    c.rejected = "has no host-visible coherent memory";
    return c;
  }
  const VkDeviceSize heap = memory.memoryHeaps[memory.memoryTypes[c.memory_type].heapIndex].size;
  c.limits.memory_bytes = static_cast<size_t>(heap / 2);
  VkDeviceSize device_heap = 0;
  for (uint32_t h = 0; h < memory.memoryHeapCount; ++h)
    if (memory.memoryHeaps[h].flags & VK_MEMORY_HEAP_DEVICE_LOCAL_BIT)
      device_heap = std::max(device_heap, memory.memoryHeaps[h].size);
  // A device without a device-local heap (none known) keeps its buffers in
  // the host-visible one.
  c.limits.device_memory_bytes = device_heap > 0 ? static_cast<size_t>(device_heap / 2) : c.limits.memory_bytes;
  c.limits.max_buffer_bytes =
      std::min<size_t>({static_cast<size_t>(p.limits.maxStorageBufferRange),
                        static_cast<size_t>(maintenance3.maxMemoryAllocationSize), c.limits.memory_bytes});
  c.limits.max_groups_x = p.limits.maxComputeWorkGroupCount[0];
  c.limits.max_groups_y = p.limits.maxComputeWorkGroupCount[1];
  c.limits.max_storage_buffers =
      std::min(p.limits.maxPerStageDescriptorStorageBuffers, p.limits.maxDescriptorSetStorageBuffers);
  if (p.limits.maxComputeWorkGroupSize[0] < 64 || p.limits.maxComputeWorkGroupInvocations < 64)
    c.rejected = "allows fewer than 64 invocations per workgroup";
  return c;
}

std::vector<Candidate> list_devices(VkInstance instance) {
  uint32_t count = 0;
  check(vkEnumeratePhysicalDevices(instance, &count, nullptr), "vkEnumeratePhysicalDevices");
  std::vector<VkPhysicalDevice> handles(count);
  check(vkEnumeratePhysicalDevices(instance, &count, handles.data()), "vkEnumeratePhysicalDevices");
  std::vector<Candidate> out;
  for (VkPhysicalDevice h : handles) out.push_back(inspect(h));
  return out;
}

// The index in `devices` of the device `wanted` selects (see Context), or
// DeviceError naming every device seen and why it was passed over.
size_t select_device(const std::vector<Candidate>& devices, const std::string& wanted, const std::string& origin,
                     bool gpu_only) {
  const bool by_index =
      !wanted.empty() && std::all_of(wanted.begin(), wanted.end(), [](unsigned char ch) { return std::isdigit(ch); });
  std::vector<std::string> why(devices.size());
  size_t best = devices.size();
  for (size_t i = 0; i < devices.size(); ++i) {
    const Candidate& c = devices[i];
    if (!c.rejected.empty())
      why[i] = c.rejected;
    else if (by_index && std::to_string(i) != wanted)
      why[i] = "is not device " + wanted;
    else if (!by_index && lowercase(c.name).find(lowercase(wanted)) == std::string::npos)
      why[i] = "name does not contain '" + wanted + "'";
    else if (gpu_only && wanted.empty() && c.type == VK_PHYSICAL_DEVICE_TYPE_CPU)
      why[i] = "is a CPU driver, slower than the cpu backend";
    else if (best == devices.size() || type_rank(c.type) < type_rank(devices[best].type))
      best = i;
  }
  if (best < devices.size()) return best;

  std::string message = "no usable Vulkan device";
  if (!wanted.empty()) message += " matches '" + wanted + "' (" + origin + ")";
  if (devices.empty()) {
    message +=
        ": the Vulkan loader found no device (install a driver; the Debian package mesa-vulkan-drivers has "
        "the lavapipe CPU driver)";
  } else {
    message += "; devices seen:";
    for (size_t i = 0; i < devices.size(); ++i) {
      const Candidate& c = devices[i];
      message += (i ? "; #" : " #") + std::to_string(i) + " '" + c.name + "' (" + type_name(c.type) + ", Vulkan " +
                 std::to_string(VK_API_VERSION_MAJOR(c.api_version)) + "." +
                 std::to_string(VK_API_VERSION_MINOR(c.api_version)) + "): " + why[i];
    }
  }
  throw DeviceError(message);
}

#ifdef KEYSMITH_SANITIZE_BUILD
// Under LeakSanitizer only: Mesa's lavapipe keeps blocks reachable from its
// own globals until exit, and the loader unloads it at vkDestroyInstance,
// after which those blocks look leaked from an "<unknown module>" that no
// suppression can name (a 128-byte realloc, every --backend vulkan or auto
// run). Kept loaded, they stay reachable and nothing is reported; a real
// leak inside it would then name libvulkan_lvp.so, which
// tests/sanitizer_suppressions.txt matches. A release build unloads as usual.
void keep_cpu_driver_loaded() {
  static void* const driver = ::dlopen("libvulkan_lvp.so", RTLD_NOW | RTLD_NODELETE);
  (void)driver;  // absent (another driver): nothing to keep
}
#endif

VkInstance create_instance() {
#ifdef KEYSMITH_SANITIZE_BUILD
  keep_cpu_driver_loaded();
#endif
  uint32_t count = 0;
  check(vkEnumerateInstanceExtensionProperties(nullptr, &count, nullptr), "vkEnumerateInstanceExtensionProperties");
  std::vector<VkExtensionProperties> available(count);
  check(vkEnumerateInstanceExtensionProperties(nullptr, &count, available.data()),
        "vkEnumerateInstanceExtensionProperties");
  VkApplicationInfo app{};
  app.sType = VK_STRUCTURE_TYPE_APPLICATION_INFO;
  app.pApplicationName = "keysmith";
  app.pEngineName = "keysmith";
  app.apiVersion = VK_API_VERSION_1_1;
  VkInstanceCreateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO;
  info.pApplicationInfo = &app;
  // Portability drivers (MoltenVK) are listed only when asked for.
  std::vector<const char*> extensions;
  if (has_extension(available, VK_KHR_PORTABILITY_ENUMERATION_EXTENSION_NAME)) {
    extensions.push_back(VK_KHR_PORTABILITY_ENUMERATION_EXTENSION_NAME);
    info.flags |= VK_INSTANCE_CREATE_ENUMERATE_PORTABILITY_BIT_KHR;
  }
  info.enabledExtensionCount = static_cast<uint32_t>(extensions.size());
  info.ppEnabledExtensionNames = extensions.data();
  VkInstance instance = VK_NULL_HANDLE;
  const VkResult created = vkCreateInstance(&info, nullptr, &instance);
  if (created == VK_ERROR_INCOMPATIBLE_DRIVER) {
    // What the loader answers when it found no driver at all.
    std::string message =
        "no Vulkan driver found (vkCreateInstance: VK_ERROR_INCOMPATIBLE_DRIVER): install a GPU driver, or the "
        "lavapipe CPU driver from the Debian package mesa-vulkan-drivers";
    for (const char* variable : {"VK_ICD_FILENAMES", "VK_DRIVER_FILES"})
      if (const char* value = std::getenv(variable)) message += std::string("; $") + variable + " is '" + value + "'";
    throw DeviceError(message);
  }
  check(created, "vkCreateInstance");
  return instance;
}

VkDevice create_device(const Candidate& c) {
  uint32_t count = 0;
  check(vkEnumerateDeviceExtensionProperties(c.handle, nullptr, &count, nullptr),
        "vkEnumerateDeviceExtensionProperties");
  std::vector<VkExtensionProperties> available(count);
  check(vkEnumerateDeviceExtensionProperties(c.handle, nullptr, &count, available.data()),
        "vkEnumerateDeviceExtensionProperties");
  // The Vulkan spec requires enabling this extension wherever it is offered.
  std::vector<const char*> extensions;
  if (has_extension(available, "VK_KHR_portability_subset")) extensions.push_back("VK_KHR_portability_subset");

  const float priority = 1.0f;
  VkDeviceQueueCreateInfo queue{};
  queue.sType = VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO;
  queue.queueFamilyIndex = c.queue_family;
  queue.queueCount = 1;
  queue.pQueuePriorities = &priority;
  VkDeviceCreateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO;
  info.queueCreateInfoCount = 1;
  info.pQueueCreateInfos = &queue;
  info.enabledExtensionCount = static_cast<uint32_t>(extensions.size());
  info.ppEnabledExtensionNames = extensions.data();
  VkDevice device = VK_NULL_HANDLE;
  check(vkCreateDevice(c.handle, &info, nullptr, &device), "vkCreateDevice");
  return device;
}

}  // namespace

void check(VkResult result, const char* what) {
  if (result == VK_SUCCESS) return;
  throw DeviceError(std::string("Vulkan ") + what + " failed: " + result_name(result));
}

Context::Context(const std::string& wanted, const std::string& origin, bool gpu_only) {
  try {
    instance_ = create_instance();
    const std::vector<Candidate> devices = list_devices(instance_);
    const Candidate& chosen = devices[select_device(devices, wanted, origin, gpu_only)];
    device_name_ = chosen.name;
    memory_type_ = chosen.memory_type;
    memory_properties_ = chosen.memory;
    constexpr VkMemoryPropertyFlags kUnified = VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT | VK_MEMORY_PROPERTY_HOST_CACHED_BIT;
    unified_memory_ = (chosen.memory.memoryTypes[memory_type_].propertyFlags & kUnified) == kUnified;
    limits_ = chosen.limits;
    device_ = create_device(chosen);
    vkGetDeviceQueue(device_, chosen.queue_family, 0, &queue_);

    VkCommandPoolCreateInfo pool{};
    pool.sType = VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO;
    pool.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
    pool.queueFamilyIndex = chosen.queue_family;
    check(vkCreateCommandPool(device_, &pool, nullptr, &command_pool_), "vkCreateCommandPool");
    VkCommandBufferAllocateInfo alloc{};
    alloc.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO;
    alloc.commandPool = command_pool_;
    alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    alloc.commandBufferCount = 1;
    check(vkAllocateCommandBuffers(device_, &alloc, &command_buffer_), "vkAllocateCommandBuffers");
    VkFenceCreateInfo fence{};
    fence.sType = VK_STRUCTURE_TYPE_FENCE_CREATE_INFO;
    check(vkCreateFence(device_, &fence, nullptr, &fence_), "vkCreateFence");
  } catch (...) {
    destroy();
    throw;
  }
}

Context::~Context() { destroy(); }

void Context::destroy() {
  if (device_ != VK_NULL_HANDLE) {
    // Nothing may be in flight when objects go; a lost device returns at once.
    vkDeviceWaitIdle(device_);
    if (fence_ != VK_NULL_HANDLE) vkDestroyFence(device_, fence_, nullptr);
    if (command_pool_ != VK_NULL_HANDLE) vkDestroyCommandPool(device_, command_pool_, nullptr);
    vkDestroyDevice(device_, nullptr);
  }
  if (instance_ != VK_NULL_HANDLE) vkDestroyInstance(instance_, nullptr);
  fence_ = VK_NULL_HANDLE;
  command_pool_ = VK_NULL_HANDLE;
  device_ = VK_NULL_HANDLE;
  instance_ = VK_NULL_HANDLE;
}

Commands::Commands(Context& context) : context_(context) {
  try {
    VkCommandBufferAllocateInfo alloc{};
    alloc.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO;
    alloc.commandPool = context_.command_pool();
    alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    alloc.commandBufferCount = 1;
    check(vkAllocateCommandBuffers(context_.device(), &alloc, &command_buffer_), "vkAllocateCommandBuffers");
    VkFenceCreateInfo fence{};
    fence.sType = VK_STRUCTURE_TYPE_FENCE_CREATE_INFO;
    check(vkCreateFence(context_.device(), &fence, nullptr, &fence_), "vkCreateFence");
  } catch (...) {
    if (command_buffer_ != VK_NULL_HANDLE)
      vkFreeCommandBuffers(context_.device(), context_.command_pool(), 1, &command_buffer_);
    throw;
  }
}

Commands::~Commands() {
  if (pending_) vkWaitForFences(context_.device(), 1, &fence_, VK_TRUE, UINT64_MAX);
  vkDestroyFence(context_.device(), fence_, nullptr);
  vkFreeCommandBuffers(context_.device(), context_.command_pool(), 1, &command_buffer_);
}

VkCommandBuffer Commands::begin() {
  wait();
  check(vkResetCommandBuffer(command_buffer_, 0), "vkResetCommandBuffer");
  VkCommandBufferBeginInfo begin{};
  begin.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO;
  begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  check(vkBeginCommandBuffer(command_buffer_, &begin), "vkBeginCommandBuffer");
  return command_buffer_;
}

void Commands::submit() {
  check(vkEndCommandBuffer(command_buffer_), "vkEndCommandBuffer");
  VkSubmitInfo submit{};
  submit.sType = VK_STRUCTURE_TYPE_SUBMIT_INFO;
  submit.commandBufferCount = 1;
  submit.pCommandBuffers = &command_buffer_;
  check(vkQueueSubmit(context_.queue(), 1, &submit, fence_), "vkQueueSubmit");
  pending_ = true;
}

void Commands::wait() {
  if (!pending_) return;
  // As Context::submit_and_wait: a hung device comes back as
  // VK_ERROR_DEVICE_LOST. The work is over either way, so the fence is reset
  // for the next submission before check() can throw.
  const VkResult waited = vkWaitForFences(context_.device(), 1, &fence_, VK_TRUE, UINT64_MAX);
  pending_ = false;
  const VkResult reset = vkResetFences(context_.device(), 1, &fence_);
  check(waited, "vkWaitForFences");
  check(reset, "vkResetFences");
}

void full_barrier(VkCommandBuffer cb) {
  constexpr VkPipelineStageFlags kStages = VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT;
  VkMemoryBarrier barrier{};
  barrier.sType = VK_STRUCTURE_TYPE_MEMORY_BARRIER;
  barrier.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
  barrier.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_READ_BIT |
                          VK_ACCESS_TRANSFER_WRITE_BIT;
  vkCmdPipelineBarrier(cb, kStages, kStages, 0, 1, &barrier, 0, nullptr, 0, nullptr);
}

void host_read_barrier(VkCommandBuffer cb) {
  VkMemoryBarrier barrier{};
  barrier.sType = VK_STRUCTURE_TYPE_MEMORY_BARRIER;
  barrier.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
  barrier.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
  vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                       VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &barrier, 0, nullptr, 0, nullptr);
}

void Context::submit_and_wait(const std::function<void(VkCommandBuffer)>& record) {
  check(vkResetCommandBuffer(command_buffer_, 0), "vkResetCommandBuffer");
  VkCommandBufferBeginInfo begin{};
  begin.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO;
  begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  check(vkBeginCommandBuffer(command_buffer_, &begin), "vkBeginCommandBuffer");
  record(command_buffer_);
  check(vkEndCommandBuffer(command_buffer_), "vkEndCommandBuffer");
  VkSubmitInfo submit{};
  submit.sType = VK_STRUCTURE_TYPE_SUBMIT_INFO;
  submit.commandBufferCount = 1;
  submit.pCommandBuffers = &command_buffer_;
  check(vkQueueSubmit(queue_, 1, &submit, fence_), "vkQueueSubmit");
  // Wait without a timeout: a hung device is reported by the driver as
  // VK_ERROR_DEVICE_LOST, which check() turns into DeviceError.
  const VkResult waited = vkWaitForFences(device_, 1, &fence_, VK_TRUE, UINT64_MAX);
  check(waited, "vkWaitForFences");
  check(vkResetFences(device_, 1, &fence_), "vkResetFences");
}

}  // namespace keysmith::vk
