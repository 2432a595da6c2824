#include "host/core/hash.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <vector>

#include "host/core/errors.h"

namespace keysmith {
namespace {

// Odd 64-bit multipliers with well-mixed bits (the golden ratio's, and the
// two of the splitmix64 finaliser).
constexpr std::uint64_t kGolden = 0x9E3779B97F4A7C15ull, kMixA = 0xBF58476D1CE4E5B9ull, kMixB = 0x94D049BB133111EBull;

std::uint64_t rotl(std::uint64_t x, int r) { return (x << r) | (x >> (64 - r)); }

std::uint64_t word(const unsigned char* p) {
  std::uint64_t w = 0;
  for (int b = 7; b >= 0; --b) w = (w << 8) | p[b];  // little-endian on every machine
  return w;
}

std::uint64_t mix(std::uint64_t x) {
  x ^= x >> 30;
  x *= kMixA;
  x ^= x >> 27;
  x *= kMixB;
  return x ^ (x >> 31);
}

}  // namespace

Hasher::Hasher(std::uint64_t seed) {
  for (int l = 0; l < 4; ++l) lane_[l] = mix(seed + kGolden * static_cast<std::uint64_t>(l + 1));
}

void Hasher::block(const unsigned char* p) {
  for (int l = 0; l < 4; ++l) lane_[l] = rotl(lane_[l] + word(p + 8 * l) * kMixA, 29) * kGolden;
}

void Hasher::update(const void* data, size_t size) {
  const auto* p = static_cast<const unsigned char*>(data);
  total_ += size;
  if (tail_size_ > 0) {
    const size_t take = std::min(size, sizeof tail_ - tail_size_);
    std::memcpy(tail_ + tail_size_, p, take);
    tail_size_ += take, p += take, size -= take;
    if (tail_size_ < sizeof tail_) return;
    block(tail_);
    tail_size_ = 0;
  }
  for (; size >= 32; p += 32, size -= 32) block(p);
  std::memcpy(tail_, p, size);
  tail_size_ = size;
}

std::uint64_t Hasher::digest() const {
  std::uint64_t h = mix(total_);
  for (int l = 0; l < 4; ++l) h = mix(h ^ lane_[l]);
  unsigned char last[32] = {};
  std::memcpy(last, tail_, tail_size_);
  for (size_t at = 0; at < tail_size_; at += 8) h = mix(h ^ word(last + at));
  return h;
}

std::uint64_t hash_bytes(const void* data, size_t size, std::uint64_t seed) {
  Hasher h(seed);
  h.update(data, size);
  return h.digest();
}

std::uint64_t hash_file(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw InputError(path + ": cannot read: " + std::strerror(errno));
  Hasher h;
  std::vector<unsigned char> buffer(size_t{4} << 20);
  for (;;) {
    const ssize_t got = ::read(fd, buffer.data(), buffer.size());
    if (got < 0 && errno == EINTR) continue;
    if (got < 0) {
      const std::string why = std::strerror(errno);
      ::close(fd);
      throw InputError(path + ": cannot read: " + why);
    }
    if (got == 0) break;
    h.update(buffer.data(), static_cast<size_t>(got));
  }
  ::close(fd);
  return h.digest();
}

std::string hex64(std::uint64_t value) {
  static const char* digits = "0123456789abcdef";
  std::string out(16, '0');
  for (int i = 15; i >= 0; --i, value >>= 4) out[static_cast<size_t>(i)] = digits[value & 15];
  return out;
}

}  // namespace keysmith
