// Render-based comparison of two blendshape sets, shape by shape: how a
// change in results is caught. Both sets are rendered through the same
// cameras (framed from A's neutral), the images compared with the metrics of
// image_diff.h, and the geometry compared vertex by vertex.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "host/core/mesh.h"
#include "host/render/image_diff.h"
#include "host/render/render_set.h"

namespace keysmith {

struct ShapeDiff {
  std::string name;                // kNeutralName for the neutrals
  double rmse = 0;                 // largest over the views
  double changed_share = 0;        // largest over the views
  double max_vertex_distance = 0;  // in the files' units
  double max_vertex_percent = 0;   // % of A's neutral bounding-box diagonal
  bool over_threshold = false;     // changed_share > SetDiffOptions::threshold in some view
};

struct SetDiff {
  std::vector<ShapeDiff> shapes;  // the neutral, then A's shapes that B has too, in A's order
  std::vector<std::string> only_in_a, only_in_b;
  double diagonal = 0;         // of A's neutral
  int over_threshold() const;  // shapes over the threshold
  bool differs() const { return over_threshold() > 0 || !only_in_a.empty() || !only_in_b.empty(); }
};

struct SetDiffOptions {
  SetRenderOptions render;
  ImageDiffOptions image;
  // Largest share of pixels allowed to change by more than the tolerance in
  // any view: 0.1% lets a few silhouette pixels flip (float rounding of a
  // result computed in float instead of double moves an edge by a sample)
  // while any visible change of a shape, even a small local one such as a
  // blink, covers far more pixels.
  double threshold = 0.001;
  std::vector<std::string> names;  // compare only these (empty: every shape both sets have)
};

// Receives each compared view: the two renders and their difference.
using DiffViewSink =
    std::function<void(const std::string& name, View view, const Image& a, const Image& b, const ImageDifference& d)>;

// Throws InputError when the vertex counts differ or a name in
// `options.names` is missing from either set.
SetDiff diff_sets(const BlendshapeSet& a, const std::string& path_a, const BlendshapeSet& b, const std::string& path_b,
                  const SetDiffOptions& options, const DiffViewSink& sink = {});

}  // namespace keysmith
