// Which kernel backend a job runs on: the one policy for every command and
// the bench. `auto` takes a Vulkan GPU when one can be set up and otherwise
// the fast CPU backend, saying why in a note: a CPU Vulkan driver (lavapipe)
// runs the same shaders several times slower than the fast CPU backend on the
// same cores (BENCHMARKS.md).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "compute/kernels.h"

namespace keysmith {

enum class BackendChoice {
  automatic,  // a Vulkan GPU, else the fast CPU backend
  cpu,        // the fast CPU backend: float32 SIMD chains
  vulkan,     // a Vulkan device (a GPU first, else a CPU driver such as lavapipe)
  reference,  // the double-precision CPU reference: the test oracle, slow
};

// "auto" | "cpu" | "vulkan" | "reference"; throws std::invalid_argument for anything else.
BackendChoice parse_backend_choice(const std::string& name);

// The backend for `choice`. `device` picks a Vulkan device (index or name
// substring; empty: $KEYSMITH_DEVICE, else the best one; with `automatic`, a
// named device is taken even if it is a CPU driver). `vulkan` throws
// DeviceError when no device can be set up; `automatic` then takes the fast
// CPU backend and appends one line saying why to `notes`.
std::unique_ptr<KernelBackend> select_backend(BackendChoice choice, const std::string& device,
                                              std::vector<std::string>& notes);

}  // namespace keysmith
