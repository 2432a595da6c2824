#include "host/render/text.h"

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include <stdexcept>

namespace keysmith {

namespace {

const char* font(const TextStyle& style) { return style.bold ? "DejaVuSans-Bold" : "DejaVuSans"; }

[[noreturn]] void no_font(const TextStyle& style, const std::string& reason) {
  throw std::runtime_error(std::string("cannot draw text labels with the font ") + font(style) + ": " + reason +
                           " (it comes with the Debian package fonts-dejavu-core)");
}

}  // namespace

void draw_text(Image& image, int x, int y, const std::string& text, const TextStyle& style) {
  if (text.empty() || image.empty()) return;
  // The ImageBuf wraps the image's own pixels: the text is drawn in place.
  OIIO::ImageBuf buffer(OIIO::ImageSpec(image.width, image.height, 4, OIIO::TypeDesc::FLOAT), image.rgba.data());
  const OIIO::ImageBufAlgo::TextAlignX align = style.align == TextAlign::left ? OIIO::ImageBufAlgo::TextAlignX::Left
                                               : style.align == TextAlign::center
                                                   ? OIIO::ImageBufAlgo::TextAlignX::Center
                                                   : OIIO::ImageBufAlgo::TextAlignX::Right;
  if (!OIIO::ImageBufAlgo::render_text(buffer, x, y, text, style.size, font(style), style.color, align,
                                       OIIO::ImageBufAlgo::TextAlignY::Baseline))
    no_font(style, buffer.geterror());
}

int text_width(const std::string& text, const TextStyle& style) {
  if (text.empty()) return 0;
  const OIIO::ROI box = OIIO::ImageBufAlgo::text_size(text, style.size, font(style));
  if (!box.defined()) no_font(style, OIIO::geterror());
  return box.width();
}

}  // namespace keysmith
