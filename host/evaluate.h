// Scoring results against the artist's shapes: per shape, the per-vertex
// distance to the reference over the vertices that move in either, in % of
// the reference neutral's bounding-box diagonal.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "host/mesh.h"
#include "host/pairs.h"

namespace keysmith {

struct ShapeScore {
  std::string name;       // result shape
  std::string reference;  // reference shape(s), "A+B" for a split one
  int moving = 0;         // vertices that move in the result or the reference
  double mean = 0, p95 = 0, max = 0;  // % of the diagonal, over the moving vertices
};

struct Evaluation {
  std::vector<ShapeScore> shapes;
  std::vector<std::string> unmatched;  // result shapes with no reference shape
  double diagonal = 0;                 // of the reference neutral
  double moving_threshold = 0;         // fraction of the diagonal
  double mean_of_means() const;        // over shapes, % of the diagonal
};

struct EvaluateOptions {
  // A vertex "moves" when it is displaced by more than this fraction of the
  // diagonal in the result or in the reference: 1e-3 (0.3 mm on a 30 cm head)
  // is above scan noise and float32 rounding, below any visible motion.
  double moving_threshold = 1e-3;
  // Not scored: result shapes of these names, or whose reference shapes all
  // have these names (the training examples).
  std::vector<std::string> exclude;
};

// Matches each result shape to the reference by exact name, then through
// `pairs` (source -> target, for results named after the source), then by
// ARKit spelling. Throws InputError when the neutrals' vertex counts differ.
Evaluation evaluate(const BlendshapeSet& result, const std::string& result_path, const BlendshapeSet& reference,
                    const std::string& reference_path, const std::optional<std::vector<NamePair>>& pairs,
                    const EvaluateOptions& options);

}  // namespace keysmith
