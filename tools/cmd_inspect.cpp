// keysmith inspect FILE: what a blendshape file holds.
#include <cstdio>

#include "host/io/blendshape_io.h"
#include "tools/cli.h"

namespace keysmith::cli {

namespace ks = keysmith;

int cmd_inspect(int argc, char** argv) {
  const Options o = parse(argc, argv, 2, command_spec("inspect"));
  if (o.positional.size() != 1) throw UsageError("inspect takes one FILE");
  const std::string& path = o.positional[0];
  const ks::BlendshapeSet set = ks::read_blendshape_set(path);
  const Eigen::RowVector3d lo = set.neutral.V.colwise().minCoeff(), hi = set.neutral.V.colwise().maxCoeff();
  std::printf("%s\n", path.c_str());
  std::printf("  vertices   %d\n  triangles  %d\n", set.vertex_count(), set.triangle_count());
  std::printf("  bounding box  min (%.6g, %.6g, %.6g)  max (%.6g, %.6g, %.6g)  diagonal %.6g\n", lo(0), lo(1), lo(2),
              hi(0), hi(1), hi(2), ks::bounding_box_diagonal(set.neutral.V));
  std::printf("  morph targets %d\n", set.shape_count());
  for (int k = 0; k < set.shape_count(); ++k) {
    const double moved = (set.shapes[static_cast<size_t>(k)] - set.neutral.V).rowwise().norm().maxCoeff();
    std::printf("    %3d  %-32s max displacement %.6g\n", k, set.names[static_cast<size_t>(k)].c_str(), moved);
  }
  return 0;
}

}  // namespace keysmith::cli
