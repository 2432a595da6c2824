#include "host/render/render_set.h"

#include <algorithm>

#include "host/core/errors.h"
#include "host/render/heat_map.h"

namespace keysmith {

const Eigen::MatrixXd& shape_positions(const BlendshapeSet& set, const std::string& path, const std::string& name) {
  const int k = set.find(name);
  if (k >= 0) return set.shapes[static_cast<size_t>(k)];
  if (name == kNeutralName) return set.neutral.V;
  std::string known;
  for (size_t i = 0; i < set.names.size() && i < 12; ++i) known += (i ? ", " : "") + set.names[i];
  if (set.names.size() > 12) known += ", ... (" + std::to_string(set.names.size()) + " shapes)";
  throw InputError(path + ": no shape '" + name + "' (it has: " + (known.empty() ? "no shapes" : known) + ")");
}

std::vector<std::string> add_paired_names(BlendshapeSet& set, const std::vector<NamePair>& pairs) {
  std::vector<std::string> added;
  for (const NamePair& p : pairs) {
    const std::string name = output_name(p.source, pairs);
    if (set.find(name) >= 0) continue;
    Eigen::MatrixXd shape;
    const bool halves = p.target.size() > 1 && std::all_of(p.target.begin(), p.target.end(),
                                                           [&](const std::string& t) { return set.find(t) >= 0; });
    if (halves) {
      shape = set.neutral.V;
      for (const std::string& t : p.target) shape += set.shapes[static_cast<size_t>(set.find(t))] - set.neutral.V;
    } else if (const int k = set.find(p.source); k >= 0) {
      shape = set.shapes[static_cast<size_t>(k)];
    } else {
      continue;
    }
    set.names.push_back(name);
    set.shapes.push_back(std::move(shape));
    added.push_back(name);
  }
  return added;
}

SetCameras frame_set(const Mesh& neutral, const SetRenderOptions& options) {
  SetCameras out;
  out.views = options.views;
  const double aspect = static_cast<double>(options.render.width) / options.render.height;
  for (View view : options.views) out.cameras.push_back(frame_view(neutral.V, view, aspect, options.framing));
  return out;
}

std::vector<Image> render_shape(const BlendshapeSet& set, const std::string& path, const std::string& name,
                                const SetCameras& cameras, const RenderOptions& options,
                                const Eigen::MatrixXf* colors) {
  return render_views(shape_positions(set, path, name), set.neutral.F, cameras.cameras, options, colors);
}

Eigen::VectorXd distance_to_reference(const BlendshapeSet& set, const std::string& path, const std::string& name,
                                      const BlendshapeSet& reference, const std::string& reference_path,
                                      HeatMode mode) {
  if (reference.vertex_count() != set.vertex_count())
    throw InputError(reference_path + ": has " + std::to_string(reference.vertex_count()) + " vertices, " + path +
                     " has " + std::to_string(set.vertex_count()) + "; heat maps need the same vertices");
  const Eigen::MatrixXd &X = shape_positions(set, path, name), &R = shape_positions(reference, reference_path, name);
  const double diagonal = bounding_box_diagonal(reference.neutral.V);
  return mode == HeatMode::split ? signed_distance_percent(X, set.neutral.V, R, reference.neutral.V, diagonal)
                                 : vertex_distance_percent(X, R, diagonal);
}

}  // namespace keysmith
