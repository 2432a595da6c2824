#include "host/render/image_diff.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace keysmith {

ImageDifference image_difference(const Image& a, const Image& b, const ImageDiffOptions& options) {
  if (a.width != b.width || a.height != b.height)
    throw std::invalid_argument("image_difference: sizes differ (" + std::to_string(a.width) + "x" +
                                std::to_string(a.height) + " and " + std::to_string(b.width) + "x" +
                                std::to_string(b.height) + ")");
  ImageDifference d;
  d.image = Image(a.width, a.height, {0, 0, 0, 1});
  const size_t pixels = static_cast<size_t>(a.width) * a.height;
  double sum_squares = 0;
  for (size_t p = 0; p < pixels; ++p) {
    const float* pa = &a.rgba[4 * p];
    const float* pb = &b.rgba[4 * p];
    double largest = 0;
    for (int c = 0; c < 3; ++c) {
      const double e = static_cast<double>(pa[c]) - pb[c];
      sum_squares += e * e;
      largest = std::max(largest, std::abs(e));
    }
    d.max_difference = std::max(d.max_difference, largest);
    const bool changed = largest > options.tolerance;
    d.changed_pixels += changed;
    const float grey = 0.35f * (0.2126f * pa[0] + 0.7152f * pa[1] + 0.0722f * pa[2]);
    float* out = &d.image.rgba[4 * p];
    if (changed) {
      const float s = std::min(1.0f, 0.25f + 3.0f * static_cast<float>(largest));
      out[0] = std::max(grey, s), out[1] = std::max(grey, 0.35f * s), out[2] = grey;
    } else {
      out[0] = out[1] = out[2] = grey;
    }
  }
  d.rmse = pixels ? std::sqrt(sum_squares / (3.0 * static_cast<double>(pixels))) : 0.0;
  d.changed_share = pixels ? static_cast<double>(d.changed_pixels) / static_cast<double>(pixels) : 0.0;
  return d;
}

}  // namespace keysmith
