// Which kernel backend a job runs on: the one policy for every command and
// the bench. `auto` takes a Vulkan device when one can be set up and otherwise
// the CPU reference, saying so in a note.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "compute/kernels.h"

namespace keysmith {

enum class BackendChoice { automatic, cpu, vulkan };

// "auto" | "cpu" | "vulkan"; throws std::invalid_argument for anything else.
BackendChoice parse_backend_choice(const std::string& name);

// The backend for `choice`. `device` picks a Vulkan device (index or name
// substring; empty: $KEYSMITH_DEVICE, else the best one). `vulkan` throws
// DeviceError when no device can be set up; `automatic` then falls back to the
// CPU backend and appends one line saying why to `notes`.
std::unique_ptr<KernelBackend> select_backend(BackendChoice choice, const std::string& device,
                                              std::vector<std::string>& notes);

}  // namespace keysmith
