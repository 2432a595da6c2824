#include "host/core/atomic_file.h"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "host/core/errors.h"

namespace keysmith {

std::string temporary_path(const std::string& path) { return path + ".tmp-" + std::to_string(::getpid()); }

void write_text_atomically(const std::string& path, const std::string& content) {
  const std::string temp = temporary_path(path);
  {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    if (!out) throw InputError(path + ": cannot write: " + std::strerror(errno));
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.close();
    if (!out) {
      std::error_code ignored;
      std::filesystem::remove(temp, ignored);
      throw InputError(path + ": cannot write: disk full or I/O error");
    }
  }
  std::error_code ec;
  std::filesystem::rename(temp, path, ec);
  if (ec) {
    std::error_code ignored;
    std::filesystem::remove(temp, ignored);
    throw InputError(path + ": cannot write: " + ec.message());
  }
}

}  // namespace keysmith
