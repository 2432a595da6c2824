// The Vulkan backend's interface when keysmith is configured with
// -DKEYSMITH_WITH_VULKAN=OFF (compute/CMakeLists.txt): no device is ever
// available, so callers fall back to the CPU backend and the tests skip.
#include "compute/device_error.h"
#include "compute/vulkan/vulkan_backend.h"

namespace keysmith {

std::unique_ptr<KernelBackend> make_vulkan_backend(const VulkanOptions&) {
  throw DeviceError("built without Vulkan (configured with -DKEYSMITH_WITH_VULKAN=OFF)");
}

bool vulkan_compiled_in() { return false; }

}  // namespace keysmith
