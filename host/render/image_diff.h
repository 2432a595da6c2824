// Image difference metrics for render-based regression checks, on the
// display-referred RGB values of image.h (what a PNG shows), alpha ignored:
//   rmse             sqrt( mean over pixels and the 3 channels of (a - b)^2 ), in [0, 1]
//   changed_share    share of pixels whose largest channel difference
//                    max_c |a_c - b_c| exceeds `tolerance`, in [0, 1]
//   max_difference   the largest channel difference anywhere
// RMSE says how much changed overall; the changed share says how much of the
// picture changed visibly, which is what a reviewer notices and what the
// `diff` command's threshold is on.
#pragma once

#include "host/render/image.h"

namespace keysmith {

struct ImageDiffOptions {
  // 3/255: above the one-step rounding of 8-bit PNGs (so a re-encoded image
  // is not "changed") and below the smallest shading change one can see in a
  // smooth gradient on a good screen (~1% of the range).
  double tolerance = 3.0 / 255.0;
};

struct ImageDifference {
  double rmse = 0;
  double changed_share = 0;
  double max_difference = 0;
  int changed_pixels = 0;
  // The picture of the difference: `a` in dimmed grey, with changed pixels in
  // red-orange, brighter where the difference is larger (full red from a 25%
  // change up), so where it changed is seen at once.
  Image image;
};

// Throws std::invalid_argument when the sizes differ.
ImageDifference image_difference(const Image& a, const Image& b, const ImageDiffOptions& options = {});

}  // namespace keysmith
