// Text labels drawn into images: DejaVu Sans (Debian package
// fonts-dejavu-core) rasterised by OpenImageIO's FreeType text renderer, so
// labels are anti-aliased and any ASCII name reads as typed.
#pragma once

#include <string>

#include "host/render/image.h"

namespace keysmith {

enum class TextAlign { left, center, right };

struct TextStyle {
  int size = 14;  // nominal height in pixels
  bool bold = false;
  Rgba color = {0.92f, 0.92f, 0.92f, 1.0f};  // sRGB
  TextAlign align = TextAlign::left;
};

// Draws `text` with its baseline at y, aligned on x as `style.align` says,
// composited over what is there. Throws std::runtime_error when the font
// cannot be found or rendered.
void draw_text(Image& image, int x, int y, const std::string& text, const TextStyle& style);

// Width in pixels `text` takes in `style`. Throws like draw_text.
int text_width(const std::string& text, const TextStyle& style);

}  // namespace keysmith
