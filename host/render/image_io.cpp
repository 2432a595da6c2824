#include "host/render/image_io.h"

#include <unistd.h>

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <vector>

#include "host/core/atomic_file.h"
#include "host/core/errors.h"

namespace keysmith {

namespace {

namespace fs = std::filesystem;

// Encodes `channels` interleaved floats per pixel as `format` in memory
// (OpenImageIO's PNG writer does not report a full disk: it leaves a 0-byte
// or truncated file and says nothing), writes the bytes to a temporary file
// that keeps the destination's extension with every write checked, then
// renames it over `path`.
void write_atomically(const std::string& path, int width, int height, int channels, const std::vector<float>& data,
                      OIIO::TypeDesc format) {
  const fs::path dest(path);
  remove_stale_temporaries(path);
  std::string name(1, '.');  // built piece by piece: GCC 12 warns (-Wrestrict, wrongly) on "." + string
  name += dest.stem().string() + ".tmp-" + std::to_string(::getpid()) + dest.extension().string();
  const fs::path temp = dest.parent_path() / name;
  auto fail = [&](const std::string& reason) {
    std::error_code ignored;
    fs::remove(temp, ignored);
    throw InputError(path + ": cannot write: " + reason);
  };
  std::unique_ptr<OIIO::ImageOutput> out = OIIO::ImageOutput::create(temp.string());
  if (!out) fail("no image writer for this extension (" + OIIO::geterror() + ")");
  if (!out->supports("ioproxy")) fail("the " + std::string(out->format_name()) + " writer cannot encode to memory");
  std::vector<unsigned char> encoded;
  OIIO::Filesystem::IOVecOutput memory(encoded);
  OIIO::ImageSpec spec(width, height, channels, format);
  if (channels == 4) spec.alpha_channel = 3;
  spec.attribute("png:compressionLevel", 9);  // the smallest PNGs (docs, goldens); zlib's slowest level is still fast
  if (!out->set_ioproxy(&memory) || !out->open(temp.string(), spec)) fail(out->geterror());
  const bool written = out->write_image(OIIO::TypeDesc::FLOAT, data.data());
  const bool closed = out->close();
  if (!written || !closed || encoded.empty()) fail(out->geterror());
  {
    std::FILE* file = std::fopen(temp.c_str(), "wb");
    if (!file) fail(std::strerror(errno));
    const bool complete = std::fwrite(encoded.data(), 1, encoded.size(), file) == encoded.size();
    const int write_errno = errno;
    // fclose flushes: a full disk may show only there.
    if (std::fclose(file) != 0 || !complete) fail(complete ? std::strerror(errno) : std::strerror(write_errno));
  }
  std::error_code ec;
  fs::rename(temp, dest, ec);
  if (ec) fail(ec.message());
}

}  // namespace

void write_png(const Image& image, const std::string& path) {
  std::vector<float> rgb(static_cast<size_t>(image.width) * image.height * 3);
  for (size_t p = 0; p < rgb.size() / 3; ++p)
    for (size_t c = 0; c < 3; ++c) rgb[3 * p + c] = image.rgba[4 * p + c];
  write_atomically(path, image.width, image.height, 3, rgb, OIIO::TypeDesc::UINT8);
}

void write_exr(const Image& image, const std::string& path) {
  std::vector<float> linear(image.rgba.size());
  for (size_t i = 0; i < linear.size(); ++i) linear[i] = i % 4 == 3 ? image.rgba[i] : srgb_to_linear(image.rgba[i]);
  write_atomically(path, image.width, image.height, 4, linear, OIIO::TypeDesc::HALF);
}

Image read_image(const std::string& path) {
  std::unique_ptr<OIIO::ImageInput> in = OIIO::ImageInput::open(path);
  if (!in) throw InputError(path + ": cannot read image: " + OIIO::geterror());
  const OIIO::ImageSpec& spec = in->spec();
  const int channels = spec.nchannels;
  std::vector<float> data(static_cast<size_t>(spec.width) * spec.height * channels);
  if (!in->read_image(0, 0, 0, channels, OIIO::TypeDesc::FLOAT, data.data()))
    throw InputError(path + ": cannot read image: " + in->geterror());
  Image image(spec.width, spec.height, {0, 0, 0, 1});
  for (size_t p = 0; p < static_cast<size_t>(spec.width) * spec.height; ++p) {
    const float* src = &data[p * channels];
    float* dst = &image.rgba[4 * p];
    if (channels >= 3) {
      std::copy_n(src, std::min(channels, 4), dst);
    } else {  // grey, perhaps with alpha
      dst[0] = dst[1] = dst[2] = src[0];
      if (channels == 2) dst[3] = src[1];
    }
  }
  return image;
}

}  // namespace keysmith
