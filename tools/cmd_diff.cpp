// keysmith diff: renders two sets shape by shape and reports which shapes
// changed, in pictures and in geometry. Exit code 4 when any shape is over the
// threshold or the sets do not have the same shapes.
#include <cstdio>
#include <filesystem>

#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "host/render/contact_sheet.h"
#include "host/render/image_io.h"
#include "host/render/render_diff.h"
#include "tools/cli.h"
#include "tools/exit_code.h"
#include "tools/render_cli.h"

namespace keysmith::cli {

namespace ks = keysmith;
namespace fs = std::filesystem;

int cmd_diff(int argc, char** argv) {
  const Options o = parse(argc, argv, 2, command_spec("diff"));
  if (o.positional.size() != 2) throw UsageError("diff takes two input files (A.glb B.glb)");
  const std::string path_a = o.positional[0], path_b = o.positional[1];
  ks::SetDiffOptions options;
  options.render = render_options(o, 256, "front,three-quarter");
  options.threshold = o.get_number("threshold", 0).value_or(100 * options.threshold) / 100;
  options.image.tolerance = o.get_number("tolerance", 0).value_or(255 * options.image.tolerance) / 255;
  if (auto s = o.get("shapes")) options.names = split_list(*s);

  const ks::BlendshapeSet a = ks::read_blendshape_set(path_a), b = ks::read_blendshape_set(path_b);
  const auto out_dir = o.get("out");
  if (out_dir) {
    std::error_code ec;
    fs::create_directories(*out_dir, ec);
    if (ec || !fs::is_directory(*out_dir))
      throw ks::InputError(*out_dir + ": cannot create output folder: " + (ec ? ec.message() : "not a directory"));
  }
  // Where anything changed: A | B | difference side by side, labelled.
  auto write_images = [&](const std::string& name, ks::View view, const ks::Image& ia, const ks::Image& ib,
                          const ks::ImageDifference& d) {
    if (!out_dir || d.changed_pixels == 0) return;
    ks::SheetLayout layout;
    layout.title = name + " (" + ks::view_name(view) + ")";
    layout.columns = 3;
    layout.column_headers = {fs::path(path_a).filename().string(), fs::path(path_b).filename().string(), "difference"};
    layout.cells = {ia, ib, d.image};
    ks::write_png(ks::compose_sheet(layout),
                  (fs::path(*out_dir) / (file_stem(name) + "_" + ks::view_name(view) + "_diff.png")).string());
  };
  const ks::SetDiff diff = ks::diff_sets(a, path_a, b, path_b, options, write_images);

  std::printf(
      "diff %s %s: %zu views at %dx%d; changed = share of pixels whose largest RGB difference is over %.3g/255\n",
      path_a.c_str(), path_b.c_str(), options.render.views.size(), options.render.render.width,
      options.render.render.height, 255 * options.image.tolerance);
  std::printf("%-24s %10s %10s %14s %10s  %s\n", "shape", "changed %", "RMSE", "max vertex d", "% diag", "verdict");
  for (const ks::ShapeDiff& s : diff.shapes)
    std::printf("%-24s %10.4f %10.6f %14.6g %10.5f  %s\n", s.name.c_str(), 100 * s.changed_share, s.rmse,
                s.max_vertex_distance, s.max_vertex_percent, s.over_threshold ? "DIFFERS" : "same");
  for (const std::string& n : diff.only_in_a) std::printf("%-24s only in %s\n", n.c_str(), path_a.c_str());
  for (const std::string& n : diff.only_in_b) std::printf("%-24s only in %s\n", n.c_str(), path_b.c_str());
  std::printf("%d of %zu shapes over the threshold (%.3g%% of pixels changed in a view)\n", diff.over_threshold(),
              diff.shapes.size(), 100 * options.threshold);
  return diff.differs() ? static_cast<int>(ExitCode::partial) : 0;
}

}  // namespace keysmith::cli
