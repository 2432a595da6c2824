// Exit codes of the `keysmith` command: part of the user-facing contract
// (README, "Exit codes"). Only tools/ maps errors to them; the library throws
// the typed errors of host/core/errors.h.
#pragma once

namespace keysmith::cli {

enum class ExitCode : int {
  success = 0,
  usage = 1,      // unknown option, missing argument
  bad_input = 2,  // unreadable / malformed / inconsistent input file
  numerical = 3,  // a solve or decomposition failed for the whole job
  partial = 4,    // some shapes failed; the others were written
  device = 5,     // the requested compute device is unavailable or failed
};

}  // namespace keysmith::cli
