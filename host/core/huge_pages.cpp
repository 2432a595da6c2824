#include "host/core/huge_pages.h"

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>

#if defined(__linux__)
#include <unistd.h>
#endif
#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace keysmith {
namespace {

constexpr const char* kTunable = "glibc.malloc.hugetlb";

// The kernel's mode, the bracketed word of
// /sys/kernel/mm/transparent_hugepage/enabled ("always [madvise] never").
std::string kernel_mode() {
  std::ifstream in("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string line;
  if (!std::getline(in, line)) return "";
  const size_t open = line.find('['), close = line.find(']');
  return open == std::string::npos || close == std::string::npos || close < open
             ? ""
             : line.substr(open + 1, close - open - 1);
}

bool glibc_has_the_tunable() {
#if defined(__GLIBC__) && (__GLIBC__ > 2 || (__GLIBC__ == 2 && __GLIBC_MINOR__ >= 35))
  return true;
#else
  return false;
#endif
}

std::string tunables() {
  const char* t = std::getenv("GLIBC_TUNABLES");
  return t ? t : "";
}

}  // namespace

bool transparent_huge_pages() {
  const std::string mode = kernel_mode();
  if (mode == "always") return true;
  return mode == "madvise" && glibc_has_the_tunable() &&
         tunables().find(std::string(kTunable) + "=1") != std::string::npos;
}

void restart_with_huge_pages([[maybe_unused]] char** argv) {
#if defined(__linux__)
  if (!glibc_has_the_tunable() || kernel_mode() != "madvise") return;
  if (const char* off = std::getenv("KEYSMITH_HUGE_PAGES"); off && std::strcmp(off, "0") == 0) return;
  const std::string before = tunables();
  if (before.find(kTunable) != std::string::npos) return;  // set already (by us, or by the user)
  const std::string after = (before.empty() ? "" : before + ":") + kTunable + "=1";
  if (setenv("GLIBC_TUNABLES", after.c_str(), 1) != 0) return;
  execv("/proc/self/exe", argv);
  // Not restarted (no /proc, say): run as we are, with the environment as it was.
  if (before.empty())
    unsetenv("GLIBC_TUNABLES");
  else
    setenv("GLIBC_TUNABLES", before.c_str(), 1);
#endif
}

void keep_freed_memory() {
#if defined(__GLIBC__)
  // 32 MiB is glibc's largest mmap threshold for 64-bit heaps; larger blocks
  // are still mapped on their own. Setting it fixes the threshold (no
  // dynamic rise), and a trim threshold that high keeps the heap's free top.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
#endif
}

}  // namespace keysmith
