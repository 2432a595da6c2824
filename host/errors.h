// Typed errors at the library's boundaries. Library code throws; only the
// command-line front catches, prints one `error:` line and maps the type to
// the documented exit code (README, "Exit codes").
#pragma once

#include <stdexcept>
#include <string>

namespace keysmith {

// Exit codes of the `keysmith` command; part of the user-facing contract.
enum class ExitCode : int {
  success = 0,
  usage = 1,         // unknown option, missing argument
  bad_input = 2,     // unreadable / malformed / inconsistent input file
  numerical = 3,     // a solve or decomposition failed for the whole job
  partial = 4,       // some shapes failed; the others were written
  device = 5,        // the requested compute device is unavailable or failed
};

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

// A compute device could not be set up or failed (no device, out of memory,
// device lost). Callers may fall back to the CPU backend.
struct DeviceError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace keysmith
