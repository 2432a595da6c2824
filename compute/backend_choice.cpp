#include "compute/backend_choice.h"

#include <stdexcept>

#include "compute/device_error.h"
#include "compute/vulkan/vulkan_backend.h"

namespace keysmith {

BackendChoice parse_backend_choice(const std::string& name) {
  if (name == "auto") return BackendChoice::automatic;
  if (name == "cpu") return BackendChoice::cpu;
  if (name == "vulkan") return BackendChoice::vulkan;
  if (name == "reference") return BackendChoice::reference;
  throw std::invalid_argument("--backend must be auto, cpu, vulkan or reference, not '" + name + "'");
}

std::unique_ptr<KernelBackend> select_backend(BackendChoice choice, const std::string& device,
                                              std::vector<std::string>& notes) {
  if (choice == BackendChoice::cpu) return make_cpu_backend();
  if (choice == BackendChoice::reference) return make_reference_backend();
  try {
    VulkanOptions options;
    options.device = device;
    options.gpu_only = choice == BackendChoice::automatic;
    return make_vulkan_backend(options);
  } catch (const DeviceError& e) {
    if (choice == BackendChoice::vulkan) throw;
    notes.push_back(std::string("backend auto: no Vulkan GPU, using the cpu backend: ") + e.what());
    return make_cpu_backend();
  }
}

}  // namespace keysmith
