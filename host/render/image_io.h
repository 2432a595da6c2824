// Images to and from files through OpenImageIO. Writes go to a temporary file
// beside the destination that is renamed over it once complete, so a failure
// never leaves a half-written image.
#pragma once

#include <string>

#include "host/render/image.h"

namespace keysmith {

// 8-bit sRGB PNG of the RGB channels (the background is already composited,
// see image.h). Throws InputError("<path>: cannot write: <reason>").
void write_png(const Image& image, const std::string& path);

// Half-float OpenEXR: linear RGB (the sRGB encoding undone, as EXR readers
// expect) and A = coverage. Throws InputError like write_png.
void write_exr(const Image& image, const std::string& path);

// Reads a PNG (or any format OpenImageIO knows) as display-referred RGBA;
// alpha is 1 where the file has none. Throws InputError("<path>: <reason>").
Image read_image(const std::string& path);

}  // namespace keysmith
