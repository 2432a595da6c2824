// keysmith render: ray-traced images of a set's shapes, optionally as error
// heat maps against a reference set and as one contact sheet.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "host/render/contact_sheet.h"
#include "host/render/heat_map.h"
#include "host/render/image_io.h"
#include "host/render/render_set.h"
#include "tools/cli.h"
#include "tools/render_cli.h"

namespace keysmith::cli {

namespace ks = keysmith;
namespace fs = std::filesystem;

namespace {

// Creates `dir` (and its parents); InputError naming it when that fails.
void make_output_folder(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir))
    throw ks::InputError(dir + ": cannot create output folder: " + (ec ? ec.message() : "not a directory"));
}

// `image` with `below` appended underneath (a colour bar under a heat map).
ks::Image stack(const ks::Image& image, const ks::Image& below) {
  ks::Image out(image.width, image.height + below.height, {0, 0, 0, 1});
  ks::paste(out, image, 0, 0);
  ks::paste(out, below, 0, image.height);
  return out;
}

}  // namespace

int cmd_render(int argc, char** argv) {
  const Options o = parse(argc, argv, 2, command_spec("render"));
  const bool sheet = o.has("sheet"), exr = o.has("exr");
  if (o.positional.size() != 1) throw UsageError("render takes one input file (IN.glb)");
  const std::string in_path = o.positional[0], out_dir = o.require("out");
  const ks::SetRenderOptions options = render_options(o, 512, "front");

  const ks::BlendshapeSet set = ks::read_blendshape_set(in_path);
  std::vector<std::string> names;
  if (auto s = o.get("shapes")) {
    names = split_list(*s);
    if (names.empty()) throw UsageError("--shapes needs at least one name");
  } else {
    names.push_back(ks::kNeutralName);
    names.insert(names.end(), set.names.begin(), set.names.end());
  }
  for (const std::string& name : names) ks::shape_positions(set, in_path, name);  // unknown names fail before any work

  // Heat maps: every distance first, so that one scale serves all images.
  const auto reference_path = o.get("reference");
  const ks::HeatMode heat_mode = o.has("heat-split") ? ks::HeatMode::split : ks::HeatMode::distance;
  std::vector<Eigen::VectorXd> distance;
  double scale = 0;
  if (reference_path) {
    ks::BlendshapeSet reference = ks::read_blendshape_set(*reference_path);
    if (auto pairs = o.get("pairs")) ks::add_paired_names(reference, ks::read_pairs(*pairs));
    double largest = 0;
    for (const std::string& name : names) {
      distance.push_back(ks::distance_to_reference(set, in_path, name, reference, *reference_path, heat_mode));
      largest = std::max(largest, distance.back().cwiseAbs().maxCoeff());
    }
    scale = o.get_number("heat-max", 0).value_or(0);
    if (scale == 0) scale = ks::nice_ceiling(largest);
    if (scale == 0) scale = 1;  // identical sets: any scale shows all clay
  } else if (o.get("heat-max") || o.has("heat-split") || o.get("pairs")) {
    throw UsageError(std::string(o.get("heat-max") ? "--heat-max"
                                 : o.get("pairs")  ? "--pairs"
                                                   : "--heat-split") +
                     " needs --reference");
  }
  make_output_folder(out_dir);

  const ks::SetCameras cameras = ks::frame_set(set.neutral, options);
  const ks::Image bar = reference_path
                            ? ks::color_bar(options.render.width, scale, fs::path(*reference_path).filename().string(),
                                            ks::kSheetBackground, heat_mode)
                            : ks::Image();
  const int cell_w = std::min(options.render.width, 256);
  const int cell_h =
      static_cast<int>(std::lround(static_cast<double>(cell_w) * options.render.height / options.render.width));
  std::vector<ks::RenderedShape> cells;
  const auto start = std::chrono::steady_clock::now();
  int written = 0;
  for (size_t k = 0; k < names.size(); ++k) {
    Eigen::MatrixXf colors;
    if (reference_path) colors = ks::heat_colors(distance[k], scale);
    const std::vector<ks::Image> views =
        ks::render_shape(set, in_path, names[k], cameras, options.render, reference_path ? &colors : nullptr);
    ks::RenderedShape cell{names[k], {}, ""};
    if (reference_path) {
      char caption[48];
      std::snprintf(caption, sizeof caption, "max %.2f%%", distance[k].cwiseAbs().maxCoeff());
      cell.caption = caption;
    }
    for (size_t v = 0; v < views.size(); ++v) {
      const std::string stem = (fs::path(out_dir) / (file_stem(names[k]) + "_" + ks::view_name(cameras.views[v]) +
                                                     (reference_path ? "_heat" : "")))
                                   .string();
      ks::write_png(reference_path ? stack(views[v], bar) : views[v], stem + ".png");
      if (exr) ks::write_exr(views[v], stem + ".exr");
      written += exr ? 2 : 1;
      if (sheet) cell.views.push_back(ks::resize(views[v], cell_w, cell_h));
    }
    if (sheet) cells.push_back(std::move(cell));
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("render: %zu shapes x %zu views at %dx%d (facing %s) in %.2f s, %.3f s per image; %d files in %s\n",
              names.size(), cameras.views.size(), options.render.width, options.render.height,
              ks::facing_name(options.framing.facing), seconds,
              seconds / static_cast<double>(names.size() * cameras.views.size()), written, out_dir.c_str());
  if (reference_path)
    std::printf("heat maps: distance to %s, colour scale 0..%g%% of its bounding-box diagonal%s\n",
                reference_path->c_str(), scale,
                heat_mode == ks::HeatMode::split ? " (cool: moved less than the reference, warm: farther)" : "");
  if (sheet) {
    const int n = static_cast<int>(cells.size());
    const int columns = std::min(n, static_cast<int>(std::ceil(std::sqrt(n * 4.0 / 3.0))));
    const ks::Image footer =
        reference_path ? ks::color_bar(std::min(520, columns * (cell_w + 8)), scale,
                                       fs::path(*reference_path).filename().string(), ks::kSheetBackground, heat_mode)
                       : ks::Image();
    const std::string title = reference_path ? in_path + " against " + *reference_path : in_path;
    const std::string sheet_path = (fs::path(out_dir) / "sheet.png").string();
    ks::write_png(ks::contact_sheet(cells, cameras.views, title, columns, footer), sheet_path);
    std::printf("sheet: %s\n", sheet_path.c_str());
  }
  return 0;
}

}  // namespace keysmith::cli
