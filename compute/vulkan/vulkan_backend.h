// The Vulkan compute backend of the kernels in compute/kernels.h: each kernel
// is one compute shader (shaders/*.comp) over all triangles (or vertices, or
// regions) x all shapes of a batch (docs/method.md, "Where the work runs"). Host
// data is double; it is converted to float at upload and back at download, and
// the results match the CPU reference to the float tolerances stated in
// tests/compute/test_vulkan_kernels.cpp. The chains of compute/chains.h are
// native: one submission per chunk of shapes, intermediates on the device
// (tests/compute/test_vulkan_chains.cpp). Batches of any size stream through
// in chunks that fit the device's buffer limits. This header includes no
// Vulkan header.
#pragma once

#include <cstddef>
#include <memory>
#include <string>

#include "compute/kernels.h"

namespace keysmith {

struct VulkanOptions {
  // Which device: a decimal index into the devices the Vulkan loader lists, or
  // a case-insensitive substring of the device name. Empty: $KEYSMITH_DEVICE,
  // else the first usable one, discrete GPUs first, then integrated, then the
  // rest (CPU drivers such as lavapipe).
  std::string device;
  // Largest storage buffer to use; 0: the device's limit (maxStorageBufferRange,
  // maxMemoryAllocationSize and half the memory heap, whichever is least).
  // Tests set it small to force a batch into several chunks.
  size_t max_buffer_bytes = 0;
  // Pass over CPU drivers (lavapipe): what `--backend auto` asks for, since on
  // a CPU the fast CPU backend is faster than a CPU Vulkan driver
  // (BENCHMARKS.md). A device named by `device` is taken whatever its type.
  bool gpu_only = false;
  // The chains (compute/chains.h) keep their data in device-local buffers,
  // filled and read back through host staging buffers and copies; where
  // device-local memory is host-visible and cached (lavapipe, integrated
  // GPUs) they skip the copies and use mapped buffers in place. True forces
  // the copies anyway: the tests run a discrete GPU's path on lavapipe.
  bool force_staging = false;
};

// Throws DeviceError when no device fits (the message lists every device seen
// and why each was rejected) or the device cannot be set up. Every later Vulkan
// failure of the backend (out of memory, device lost) is a DeviceError too.
// Inputs whose indices are out of range throw std::invalid_argument. One
// backend is driven from one thread at a time.
std::unique_ptr<KernelBackend> make_vulkan_backend(const VulkanOptions& options = {});

// False when keysmith was configured with -DKEYSMITH_WITH_VULKAN=OFF; then
// make_vulkan_backend always throws DeviceError.
bool vulkan_compiled_in();

}  // namespace keysmith
