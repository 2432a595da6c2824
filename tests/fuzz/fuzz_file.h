// What the harnesses share: the fuzzer's bytes as a file (the readers take
// paths), in a folder of this process's own, and the rule that an InputError
// is an answer, not a finding.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>

namespace keysmith::fuzz {

// A folder for this process's files, under $TMPDIR (made once, kept: the
// fuzzer runs millions of inputs and the files are rewritten each time).
inline const std::filesystem::path& scratch() {
  static const std::filesystem::path folder = [] {
    auto p = std::filesystem::temp_directory_path() / ("keysmith-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(p);
    return p;
  }();
  return folder;
}

// Writes `size` bytes to scratch()/name and returns its path.
inline std::string write_file(const std::string& name, const uint8_t* data, size_t size) {
  const std::string path = (scratch() / name).string();
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return path;
}

}  // namespace keysmith::fuzz
