// keysmith regions: automatic regions of a target from its artist examples.
#include <cstdio>

#include "host/io/blendshape_io.h"
#include "host/method/auto_regions.h"
#include "tools/cli.h"

namespace keysmith::cli {

namespace ks = keysmith;

int cmd_regions(int argc, char** argv) {
  const Options o = parse(argc, argv, 2, command_spec("regions"));
  if (!o.positional.empty()) throw UsageError("regions takes no positional argument '" + o.positional[0] + "'");
  const std::string target_path = o.require("target"), out = o.require("out");
  ks::AutoRegionOptions options;
  if (auto c = o.get_int("count", 1)) options.count = *c;
  if (auto w = o.get_number("position-weight", 0.0)) options.position_weight = *w;
  if (auto seed = o.get_int("seed", 0)) options.seed = static_cast<unsigned>(*seed);
  const ks::BlendshapeSet target = ks::read_blendshape_set(target_path);
  const auto fields = ks::example_displacements(target, split_list(o.get("examples").value_or("")));
  const ks::Regions regions = ks::automatic_regions(target.neutral.V, target.neutral.F, fields, options);
  ks::write_regions(regions, out);
  std::printf("regions: %d regions over %d triangles written to %s (%s)\n", regions.count, target.triangle_count(),
              out.c_str(), regions.source.c_str());
  return 0;
}

}  // namespace keysmith::cli
