// Writing a file so that a failure never leaves a half-written one: the
// content goes to a temporary file beside the destination, which is renamed
// over it only once complete.
#pragma once

#include <string>

namespace keysmith {

// Writes `content` to `path` atomically; throws InputError("<path>: cannot
// write: <reason>") on failure, leaving no temporary file behind.
void write_text_atomically(const std::string& path, const std::string& content);

}  // namespace keysmith
