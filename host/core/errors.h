// Typed errors at the library's boundaries. Library code throws; only the
// command-line front catches, prints one `error:` line and maps the type to
// the documented exit code (README, "Exit codes").
#pragma once

#include <stdexcept>
#include <string>

#include "compute/device_error.h"  // DeviceError, thrown by the kernel backends

namespace keysmith {

// Malformed or inconsistent input. The message names the file and the cause,
// e.g. "targets.glb: morph target 12 'jawOpen' has 1219 vertices, neutral has 1220".
struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// A numerical failure: a singular system, an inverted mapping that cannot be
// handled, a non-finite value produced by a solve.
struct NumericalError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace keysmith
