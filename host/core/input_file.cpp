#include "host/core/input_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "host/core/errors.h"

namespace keysmith {

int open_regular_file(const std::string& path, std::uint64_t& size, std::string& why) {
  // O_NONBLOCK: opening a FIFO returns at once instead of waiting for a
  // writer; it changes nothing for a regular file, whose reads never block.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) {
    why = std::strerror(errno);
    return -1;
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    why = std::strerror(errno);
    ::close(fd);
    return -1;
  }
  if (!S_ISREG(st.st_mode)) {
    why = S_ISDIR(st.st_mode) ? "it is a folder" : "it is not a regular file (a FIFO, device or socket)";
    ::close(fd);
    return -1;
  }
  size = static_cast<std::uint64_t>(st.st_size);
  return fd;
}

std::string read_regular_file(const std::string& path) {
  std::uint64_t size = 0;
  std::string why;
  const int fd = open_regular_file(path, size, why);
  if (fd < 0) throw InputError(path + ": cannot open file: " + why);
  std::string text;
  // Read to the end, not to `size`: a file that grows meanwhile is read whole
  // and one that shrinks ends early; both are then parsed as they are.
  text.resize(static_cast<size_t>(size));
  size_t have = 0;
  for (;;) {
    if (have == text.size()) text.resize(text.size() + 65536);
    const ssize_t got = ::read(fd, text.data() + have, text.size() - have);
    if (got < 0 && errno == EINTR) continue;
    if (got < 0) {
      const std::string reason = std::strerror(errno);
      ::close(fd);
      throw InputError(path + ": cannot read file: " + reason);
    }
    if (got == 0) break;
    have += static_cast<size_t>(got);
  }
  ::close(fd);
  text.resize(have);
  return text;
}

}  // namespace keysmith
