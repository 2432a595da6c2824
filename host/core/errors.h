// Typed errors at the library's boundaries: the public ones of
// include/keysmith/errors.h (UsageError, InputError, NumericalError,
// DeviceError, Cancelled), each carrying its exit-code category. Library code
// throws; the command-line front and the Python module catch, print one
// `error:` line or raise, and the kind gives the documented exit code
// (README, "Exit codes").
#pragma once

#include "keysmith/errors.h"
