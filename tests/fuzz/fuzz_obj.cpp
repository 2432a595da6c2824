// The OBJ folder reader: the bytes split at the first NUL into Neutral.obj
// and one expression (the whole input is the neutral when there is none).
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <filesystem>

#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "tests/fuzz/fuzz_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto* split = static_cast<const uint8_t*>(std::memchr(data, 0, size));
  const size_t neutral_size = split ? static_cast<size_t>(split - data) : size;
  std::filesystem::create_directories(keysmith::fuzz::scratch() / "obj");
  keysmith::fuzz::write_file("obj/Neutral.obj", data, neutral_size);
  const std::filesystem::path shape = keysmith::fuzz::scratch() / "obj" / "smile.obj";
  if (split)
    keysmith::fuzz::write_file("obj/smile.obj", split + 1, size - neutral_size - 1);
  else
    std::filesystem::remove(shape);
  try {
    const auto source = keysmith::open_shape_source((keysmith::fuzz::scratch() / "obj").string());
    for (int k = 0; k < source->shape_count(); ++k) {
      try {
        (void)source->shape(k);
      } catch (const keysmith::InputError&) {}
    }
  } catch (const keysmith::InputError&) {}
  return 0;
}
