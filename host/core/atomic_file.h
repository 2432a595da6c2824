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

// Removes what killed runs (kill -9, a node lost) left beside `path`: the
// files and folders "<name>.tmp-<pid>..." and ".<stem>.tmp-<pid>..." whose
// process no longer runs on this machine. A writer calls it before it starts,
// so stale temporaries do not pile up beside outputs that are rewritten. Two
// machines writing one output on a shared file system would remove each
// other's; keysmith's outputs have one writer each (shards write parts).
void remove_stale_temporaries(const std::string& path);

// Writes `content` to `path` atomically; throws InputError("<path>: cannot
// write: <reason>") on failure, leaving no temporary file behind.
void write_text_atomically(const std::string& path, const std::string& content);

}  // namespace keysmith
