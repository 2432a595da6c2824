#include "host/core/atomic_file.h"

#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "host/core/errors.h"

namespace keysmith {

std::string temporary_path(const std::string& path) { return path + ".tmp-" + std::to_string(::getpid()); }

void remove_stale_temporaries(const std::string& path) {
  namespace fs = std::filesystem;
  const fs::path dest(path);
  // Appended piece by piece: GCC 12 warns (-Wrestrict, wrongly) on "." + string.
  std::string hidden(1, '.');
  hidden += dest.stem().string();
  hidden += ".tmp-";
  const std::string prefixes[] = {dest.filename().string() + ".tmp-", hidden};
  std::error_code ec;
  const fs::path folder = dest.parent_path().empty() ? fs::path(".") : dest.parent_path();
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    for (const std::string& prefix : prefixes) {
      if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) continue;
      size_t digits = prefix.size();
      while (digits < name.size() && name[digits] >= '0' && name[digits] <= '9') ++digits;
      if (digits == prefix.size() || digits - prefix.size() > 9) continue;
      const auto pid = static_cast<pid_t>(std::stol(name.substr(prefix.size(), digits - prefix.size())));
      // kill(pid, 0) asks only whether the process exists.
      if (pid == ::getpid() || ::kill(pid, 0) == 0 || errno != ESRCH) continue;
      std::error_code ignored;
      fs::remove_all(it->path(), ignored);
      break;
    }
  }
}

void write_text_atomically(const std::string& path, const std::string& content) {
  remove_stale_temporaries(path);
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
