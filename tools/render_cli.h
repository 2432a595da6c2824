// Options shared by the rendering subcommands (render, diff, sheet): image
// size, views, facing, sample counts. Header-only: tools/CMakeLists.txt builds
// cli.cpp and the cmd_*.cpp files.
#pragma once

#include <cctype>
#include <string>
#include <vector>

#include "host/render/render_set.h"
#include "tools/cli.h"

namespace keysmith::cli {

// --size WxH (default `default_size`), --views a,b (default `default_views`),
// --facing +z|-z|+x|-x (default +z, glTF's convention), --samples N (N x N primary
// rays per pixel), --threads N.
inline SetRenderOptions render_options(const Options& o, int default_size, const std::string& default_views) {
  SetRenderOptions r;
  const std::string size = o.get("size").value_or(std::to_string(default_size) + "x" + std::to_string(default_size));
  const auto x = size.find('x');
  if (x == std::string::npos) throw UsageError("--size needs WIDTHxHEIGHT, e.g. 512x512, got '" + size + "'");
  r.render.width = parse_int("size", size.substr(0, x), 8, 8192);
  r.render.height = parse_int("size", size.substr(x + 1), 8, 8192);
  r.views.clear();
  for (const std::string& name : split_list(o.get("views").value_or(default_views))) {
    const auto view = view_from_name(name);
    if (!view) throw UsageError("--views: unknown view '" + name + "' (front, three-quarter, side)");
    r.views.push_back(*view);
  }
  if (r.views.empty()) throw UsageError("--views needs at least one view");
  if (auto f = o.get("facing")) {
    const auto facing = facing_from_name(*f);
    if (!facing) throw UsageError("--facing must be +z, -z, +x or -x, got '" + *f + "'");
    r.framing.facing = *facing;
  }
  if (auto s = o.get_int("samples", 1, 8)) r.render.pixel_samples = *s;
  if (auto t = o.get_int("threads", 1, 1024)) r.render.threads = *t;
  return r;
}

// A shape name as a file name: characters other than letters, digits, '-',
// '_' and '.' become '_'.
inline std::string file_stem(const std::string& name) {
  std::string s = name;
  for (char& c : s)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_' && c != '.') c = '_';
  return s;
}

}  // namespace keysmith::cli
