// Opening the files a user names as input: only regular files are read. A
// folder, a FIFO, a device or a socket is refused at once, without blocking
// (opening a FIFO for reading waits for a writer; /dev/zero never ends), so
// a wrong path fails with a message instead of hanging a batch job.
#pragma once

#include <cstdint>
#include <string>

namespace keysmith {

// Opens `path` read-only. Returns the descriptor and sets `size`, or returns
// -1 and sets `why` ("it is a folder", "it is not a regular file (a FIFO,
// device or socket)", or the system's reason).
int open_regular_file(const std::string& path, std::uint64_t& size, std::string& why);

// The whole content of the regular file at `path`; throws InputError
// "<path>: cannot open file: <why>" or "<path>: cannot read file: <reason>".
std::string read_regular_file(const std::string& path);

}  // namespace keysmith
