// Writing a file so that a failure never leaves a half-written one: the
// content goes to a temporary file beside the destination, which is renamed
// over it only once complete.
#pragma once

#include <string>

namespace keysmith {

// The temporary file an atomic write of `path` goes through: "<path>.tmp-<pid>",
// beside the destination so that the final rename stays on one file system.
// One atomic write of a given destination per process at a time.
std::string temporary_path(const std::string& path);

// Writes `content` to `path` atomically; throws InputError("<path>: cannot
// write: <reason>") on failure, leaving no temporary file behind.
void write_text_atomically(const std::string& path, const std::string& content);

}  // namespace keysmith
