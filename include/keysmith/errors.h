// The errors keysmith throws, one type per kind of failure. Each carries the
// exit code the `keysmith` command gives for it (README, "Exit codes"), so a
// program calling the library can report failures as the command does; the
// message is one line naming the file and the cause ("targets.glb: morph
// target 12 'jawOpen' has 1219 vertices, neutral has 1220").
#pragma once

#include <stdexcept>
#include <string>

#include "keysmith/export.h"

namespace keysmith {

// The exit-code category of an error (README, "Exit codes").
enum class ErrorKind : int {
  usage = 1,      // an option out of range, an unknown choice, a bad combination
  input = 2,      // an unreadable, malformed or inconsistent input file
  numerical = 3,  // a solve or decomposition failed for the whole job
  device = 5,     // the requested compute device is unavailable or failed
  cancelled = 130,  // the caller's progress callback or cancel check stopped the job (as SIGINT does a shell's)
};

class KEYSMITH_API Error : public std::runtime_error {
 public:
  Error(ErrorKind kind, const std::string& message) : std::runtime_error(message), kind_(kind) {}
  ErrorKind kind() const noexcept { return kind_; }
  int exit_code() const noexcept { return static_cast<int>(kind_); }

 private:
  ErrorKind kind_;
};

// A mistake in how keysmith was asked: an option's value or a combination.
struct KEYSMITH_API UsageError : Error {
  explicit UsageError(const std::string& message) : Error(ErrorKind::usage, message) {}
};
// Malformed or inconsistent input; the message names the file and the cause.
struct KEYSMITH_API InputError : Error {
  explicit InputError(const std::string& message) : Error(ErrorKind::input, message) {}
};
// A numerical failure: a singular system, an inverted mapping that cannot be
// handled, a non-finite value produced by a solve.
struct KEYSMITH_API NumericalError : Error {
  explicit NumericalError(const std::string& message) : Error(ErrorKind::numerical, message) {}
};
// The compute device asked for cannot be set up, or failed.
struct KEYSMITH_API DeviceError : Error {
  explicit DeviceError(const std::string& message) : Error(ErrorKind::device, message) {}
};
// The caller stopped the job (Options::cancelled, or a progress callback that
// threw it). Nothing is written.
struct KEYSMITH_API Cancelled : Error {
  explicit Cancelled(const std::string& message = "cancelled") : Error(ErrorKind::cancelled, message) {}
};

}  // namespace keysmith
