// A fast 64-bit hash of bytes, for noticing that data changed: a job's inputs
// between a run and its resumption, a shape's bytes in a data file left by a
// killed process. Not cryptographic. The same bytes give the same value on
// every run and machine (little-endian words), however they are fed in.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace keysmith {

class Hasher {
 public:
  explicit Hasher(std::uint64_t seed = 0);
  void update(const void* data, size_t size);
  void update(const std::string& text) { update(text.data(), text.size()); }
  std::uint64_t digest() const;  // of everything fed so far; update() may go on

 private:
  void block(const unsigned char* p);  // 32 bytes into the four lanes
  std::uint64_t lane_[4];
  unsigned char tail_[32];
  size_t tail_size_ = 0;
  std::uint64_t total_ = 0;
};

std::uint64_t hash_bytes(const void* data, size_t size, std::uint64_t seed = 0);

// The hash of a file's contents, read in large blocks. Throws InputError
// "<path>: cannot read: <reason>".
std::uint64_t hash_file(const std::string& path);

// 16 lower-case hex digits.
std::string hex64(std::uint64_t value);

}  // namespace keysmith
