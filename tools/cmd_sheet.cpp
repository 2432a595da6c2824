// keysmith sheet: the comparison sheet, one row per expression and one column
// per version of it (e.g. source, transfer, retarget, artist), with optional
// heat-map columns against one of them.
#include <algorithm>
#include <cstdio>

#include "host/io/blendshape_io.h"
#include "host/io/pairs.h"
#include "host/render/contact_sheet.h"
#include "host/render/image_io.h"
#include "tools/cli.h"
#include "tools/render_cli.h"

namespace keysmith::cli {

namespace ks = keysmith;

int cmd_sheet(int argc, char** argv) {
  const Options o = parse(argc, argv, 2, command_spec("sheet"));
  if (!o.positional.empty()) throw UsageError("sheet takes no positional argument '" + o.positional[0] + "'");
  const std::string out_path = o.require("out");
  ks::ComparisonOptions options;
  options.render = render_options(o, 256, "front");
  if (options.render.views.size() != 1) throw UsageError("sheet shows one view: give --views with one name");

  std::vector<ks::SheetColumn> columns;
  for (const std::string& spec : split_list(o.require("columns"))) {
    const auto eq = spec.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == spec.size())
      throw UsageError("--columns needs LABEL=FILE items separated by commas, got '" + spec + "'");
    const std::string path = spec.substr(eq + 1);
    columns.push_back({spec.substr(0, eq), path, ks::read_blendshape_set(path)});
  }
  if (columns.empty()) throw UsageError("--columns needs at least one LABEL=FILE");
  // With a pairs file, every column also knows each expression by its result
  // name, so a source column lines up with the target's.
  std::vector<std::string> paired;
  if (auto pairs_path = o.get("pairs")) {
    const std::vector<ks::NamePair> pairs = ks::read_pairs(*pairs_path);
    for (ks::SheetColumn& c : columns) ks::add_paired_names(c.set, pairs);
    for (const ks::NamePair& p : pairs) {
      const std::string name = ks::output_name(p.source, pairs);
      if (std::any_of(columns.begin(), columns.end(), [&](const ks::SheetColumn& c) { return c.set.find(name) >= 0; }))
        paired.push_back(name);
    }
  }
  if (auto rows = o.get("rows")) {
    options.rows = split_list(*rows);
  } else if (o.get("pairs")) {
    options.rows = paired;
  } else {  // every expression of any column, in the order first seen
    for (const ks::SheetColumn& c : columns)
      for (const std::string& n : c.set.names)
        if (std::find(options.rows.begin(), options.rows.end(), n) == options.rows.end()) options.rows.push_back(n);
  }
  if (options.rows.empty()) throw UsageError("--rows: no expressions to show");
  options.heat_against = o.get("heat");
  if (options.heat_against && std::none_of(columns.begin(), columns.end(),
                                           [&](const ks::SheetColumn& c) { return c.label == *options.heat_against; }))
    throw UsageError("--heat " + *options.heat_against + ": no column has that label");
  options.heat_max_percent = o.get_number("heat-max", 0).value_or(0);
  if (o.has("heat-split")) {
    if (!options.heat_against) throw UsageError("--heat-split needs --heat");
    options.heat_mode = ks::HeatMode::split;
  }

  options.title = o.get("title").value_or("");
  const ks::Image sheet = ks::comparison_sheet(columns, options);
  ks::write_png(sheet, out_path);
  std::printf("sheet: %zu rows x %zu sets (%s view) written to %s (%dx%d)\n", options.rows.size(), columns.size(),
              ks::view_name(options.render.views.front()), out_path.c_str(), sheet.width, sheet.height);
  return 0;
}

}  // namespace keysmith::cli
