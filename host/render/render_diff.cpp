#include "host/render/render_diff.h"

#include <algorithm>

#include "host/core/errors.h"

namespace keysmith {

int SetDiff::over_threshold() const {
  return static_cast<int>(
      std::count_if(shapes.begin(), shapes.end(), [](const ShapeDiff& s) { return s.over_threshold; }));
}

SetDiff diff_sets(const BlendshapeSet& a, const std::string& path_a, const BlendshapeSet& b, const std::string& path_b,
                  const SetDiffOptions& options, const DiffViewSink& sink) {
  if (a.vertex_count() != b.vertex_count())
    throw InputError(path_b + ": has " + std::to_string(b.vertex_count()) + " vertices, " + path_a + " has " +
                     std::to_string(a.vertex_count()) + "; diff compares sets of the same vertices");
  SetDiff out;
  out.diagonal = bounding_box_diagonal(a.neutral.V);
  std::vector<std::string> names = options.names;
  if (names.empty()) {
    names.push_back(kNeutralName);
    for (const std::string& n : a.names) (b.find(n) >= 0 ? names : out.only_in_a).push_back(n);
    for (const std::string& n : b.names)
      if (a.find(n) < 0) out.only_in_b.push_back(n);
  }
  // The same cameras for both: a change of B's neutral shows as a change.
  const SetCameras cameras = frame_set(a.neutral, options.render);
  for (const std::string& name : names) {
    const Eigen::MatrixXd& XA = shape_positions(a, path_a, name);
    const Eigen::MatrixXd& XB = shape_positions(b, path_b, name);
    const std::vector<Image> ia = render_views(XA, a.neutral.F, cameras.cameras, options.render.render);
    const std::vector<Image> ib = render_views(XB, b.neutral.F, cameras.cameras, options.render.render);
    ShapeDiff s;
    s.name = name;
    s.max_vertex_distance = (XA - XB).rowwise().norm().maxCoeff();
    s.max_vertex_percent = out.diagonal > 0 ? 100 * s.max_vertex_distance / out.diagonal : 0;
    for (size_t v = 0; v < ia.size(); ++v) {
      const ImageDifference d = image_difference(ia[v], ib[v], options.image);
      s.rmse = std::max(s.rmse, d.rmse);
      s.changed_share = std::max(s.changed_share, d.changed_share);
      if (sink) sink(name, cameras.views[v], ia[v], ib[v], d);
    }
    s.over_threshold = s.changed_share > options.threshold;
    out.shapes.push_back(s);
  }
  return out;
}

}  // namespace keysmith
