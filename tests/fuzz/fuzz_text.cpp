// The text readers: the first byte picks markers, region labels, pairs or a
// correspondence file; the rest is the file. The meshes they are read
// against are small and fixed (a correspondence file's key line, when its
// counts are small, is taken as the key, so that the fuzzer gets past it).
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <sstream>
#include <string>

#include "host/core/errors.h"
#include "host/io/markers.h"
#include "host/io/pairs.h"
#include "host/io/regions.h"
#include "host/method/correspondence/correspondence_cache.h"
#include "tests/fuzz/fuzz_file.h"

namespace {

// A 4 x 4 vertex grid's triangles: 16 vertices, 18 triangles.
Eigen::MatrixXi grid_triangles() {
  Eigen::MatrixXi F(18, 3);
  int t = 0;
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 3; ++i) {
      const int a = 4 * j + i;
      F.row(t++) << a, a + 1, a + 5;
      F.row(t++) << a, a + 5, a + 4;
    }
  return F;
}

keysmith::CorrespondenceKey key_of(const std::string& text) {
  keysmith::CorrespondenceKey key{16, 18, 16, 18, 0};
  std::istringstream in(text);
  std::string line, word;
  std::getline(in, line);
  if (!std::getline(in, line)) return key;
  std::istringstream fields(line);
  keysmith::CorrespondenceKey k;
  std::string hex;
  if (fields >> word >> k.source_vertices >> k.source_triangles >> k.target_vertices >> k.target_triangles >> hex &&
      word == "key" && k.source_vertices >= 0 && k.source_vertices <= 1000 && k.source_triangles >= 0 &&
      k.source_triangles <= 1000 && k.target_vertices >= 0 && k.target_vertices <= 1000 && k.target_triangles >= 0 &&
      k.target_triangles <= 1000) {
    k.hash = std::strtoull(hex.c_str(), nullptr, 16);
    return k;
  }
  return key;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const int reader = data[0] % 4;
  const std::string path = keysmith::fuzz::write_file("input.txt", data + 1, size - 1);
  static const Eigen::MatrixXi F = grid_triangles();
  try {
    switch (reader) {
      case 0: (void)keysmith::read_markers(path, 16, 16); break;
      case 1: (void)keysmith::read_regions(path, F, 16); break;
      case 2: (void)keysmith::read_pairs(path); break;
      default:
        (void)keysmith::load_correspondence(path,
                                            key_of(std::string(reinterpret_cast<const char*>(data + 1), size - 1)));
    }
  } catch (const keysmith::InputError&) {}
  return 0;
}
