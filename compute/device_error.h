// The one error type of compute/: a compute device could not be set up or
// failed (no device, out of memory, device lost). Callers may fall back to
// the CPU backend (select_backend). host/core/errors.h re-exports it beside
// the host's own error types.
#pragma once

#include <stdexcept>

namespace keysmith {

struct DeviceError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace keysmith
