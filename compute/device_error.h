// The one error type of compute/: a compute device could not be set up or
// failed (no device, out of memory, device lost). Callers may fall back to
// the CPU backend (select_backend). It is the public DeviceError
// (include/keysmith/errors.h); host/core/errors.h gives the others.
#pragma once

#include "keysmith/errors.h"
