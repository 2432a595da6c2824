// The library's side of the public Blendshapes (include/keysmith/blendshapes.h):
// its data, and the views the method's code takes of it: a ShapeSource that
// forms each expression's positions when a batch asks for it, and a
// BlendshapeSet for a target (whose examples are read whole anyway).
#pragma once

#include <memory>
#include <optional>
#include <string>

#include "host/core/mesh.h"
#include "host/io/scene_context.h"
#include "host/io/shape_source.h"
#include "keysmith/blendshapes.h"

namespace keysmith {

struct Blendshapes::Data {
  Vertices vertices;
  Triangles triangles;
  std::vector<std::string> names;
  std::shared_ptr<const double> deltas;  // names.size() x 3n, row-major; null when there are none
  std::string label;
  std::optional<SceneContext> scene;  // where the mesh sat in its glTF file
  Mesh mesh;                          // the neutral as the method's code takes it (column-major)
};

// A source over `shapes`, which must outlive it: shape(k) = neutral + delta k.
std::unique_ptr<ShapeSource> blendshapes_source(const Blendshapes& shapes);
// Every expression as absolute positions.
BlendshapeSet to_blendshape_set(const Blendshapes& shapes);
// The set whose neutral is `neutral` (with its label and scene) and whose
// expressions are `positions` (absolute, n x 3 each).
Blendshapes from_positions(const Blendshapes& neutral, const std::vector<std::string>& names,
                           const std::vector<const Eigen::MatrixXd*>& positions);

}  // namespace keysmith
