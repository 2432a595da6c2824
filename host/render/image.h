// The image every rendering stage passes around: a plain float RGBA raster.
// Values are display-referred (sRGB-encoded, in [0, 1]) so that what the
// metrics of image_diff.h measure is what a PNG shows; the renderer averages
// its samples in linear light before encoding. Alpha is coverage (the share of
// a pixel's samples that hit the mesh); the background is already composited
// into RGB, so alpha is information, not something to blend with.
#pragma once

#include <array>
#include <cstddef>
#include <vector>

namespace keysmith {

using Rgba = std::array<float, 4>;

struct Image {
  int width = 0, height = 0;
  std::vector<float> rgba;  // width * height * 4, row-major, top row first

  Image() = default;
  Image(int w, int h, const Rgba& fill) : width(w), height(h), rgba(static_cast<std::size_t>(w) * h * 4) {
    for (std::size_t i = 0; i < rgba.size(); i += 4)
      for (int c = 0; c < 4; ++c) rgba[i + c] = fill[c];
  }
  float* pixel(int x, int y) { return &rgba[(static_cast<std::size_t>(y) * width + x) * 4]; }
  const float* pixel(int x, int y) const { return &rgba[(static_cast<std::size_t>(y) * width + x) * 4]; }
  bool empty() const { return width == 0 || height == 0; }
};

// sRGB transfer function (IEC 61966-2-1) and its inverse, per channel.
float linear_to_srgb(float linear);
float srgb_to_linear(float encoded);

// `image` resampled to w x h with a Lanczos filter (OpenImageIO), for sheet
// cells smaller than the renders they show.
Image resize(const Image& image, int w, int h);

// Copies `src` into `dst` with its top-left corner at (x, y), clipped to `dst`.
void paste(Image& dst, const Image& src, int x, int y);

}  // namespace keysmith
