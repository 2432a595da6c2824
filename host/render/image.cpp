#include "host/render/image.h"

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include <algorithm>
#include <cmath>

namespace keysmith {

float linear_to_srgb(float linear) {
  const float c = std::clamp(linear, 0.0f, 1.0f);
  return c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
}

float srgb_to_linear(float encoded) {
  const float c = std::clamp(encoded, 0.0f, 1.0f);
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

Image resize(const Image& image, int w, int h) {
  if (w == image.width && h == image.height) return image;
  // Filtered in linear light, as the renderer averages its samples, so thin
  // bright or dark features keep their weight; Lanczos lobes clamped after.
  Image linear = image;
  for (size_t i = 0; i < linear.rgba.size(); ++i)
    if (i % 4 != 3) linear.rgba[i] = srgb_to_linear(linear.rgba[i]);
  const OIIO::ImageBuf src(OIIO::ImageSpec(image.width, image.height, 4, OIIO::TypeDesc::FLOAT), linear.rgba.data());
  Image out(w, h, {0, 0, 0, 0});
  OIIO::ImageBuf dst(OIIO::ImageSpec(w, h, 4, OIIO::TypeDesc::FLOAT), out.rgba.data());
  OIIO::ImageBufAlgo::resize(dst, src, "lanczos3");
  for (size_t i = 0; i < out.rgba.size(); ++i)
    out.rgba[i] = i % 4 == 3 ? std::clamp(out.rgba[i], 0.0f, 1.0f) : linear_to_srgb(out.rgba[i]);
  return out;
}

void paste(Image& dst, const Image& src, int x, int y) {
  const int x0 = std::max(0, x), y0 = std::max(0, y);
  const int x1 = std::min(dst.width, x + src.width), y1 = std::min(dst.height, y + src.height);
  for (int j = y0; j < y1; ++j)
    for (int i = x0; i < x1; ++i) std::copy_n(src.pixel(i - x, j - y), 4, dst.pixel(i, j));
}

}  // namespace keysmith
