// The glTF reader (GLB and .gltf): the bytes as a file, read as a shape
// source is read by every command: the neutral, the names, every shape.
#include <cstddef>
#include <cstdint>

#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "tests/fuzz/fuzz_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = keysmith::fuzz::write_file("input.glb", data, size);
  try {
    const auto source = keysmith::open_shape_source(path);
    for (int k = 0; k < source->shape_count(); ++k) {
      try {
        (void)source->shape(k);
      } catch (const keysmith::InputError&) {
        // One bad shape fails alone; the others are still read.
      }
    }
  } catch (const keysmith::InputError&) {}
  return 0;
}
