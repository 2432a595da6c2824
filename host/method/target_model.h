// Everything the method needs of the target that does not depend on an
// expression, computed once per target: the weld of its seam copies, the rest
// frames of its triangles (docs/method.md §0) and the factored identity system
// that every retargeted keyshape is solved with (§5).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "compute/kernels.h"
#include "host/core/mesh.h"
#include "host/core/weld.h"
#include "host/method/poisson_system.h"

namespace keysmith {

struct TargetModel {
  const BlendshapeSet* set = nullptr;
  Weld weld;
  Eigen::MatrixXd V0;  // welded rest positions
  RestFrames rest;     // on welded vertices, triangles in file order
  TrianglePairs identity_rows;
  std::unique_ptr<PoissonSystem> identity_system;
  double diagonal = 0;  // principal_diagonal of the neutral (mesh_ops.h)
};

// Welds `target`'s coincident vertices, computes its rest frames and factors
// its identity system. Throws NumericalError when the system cannot be
// factored. Keeps a pointer to `target`, which must outlive the model.
TargetModel prepare_target(const BlendshapeSet& target);

// The facts about a prepared target a user should know (welded vertices,
// degenerate triangles, connected pieces), one line each.
std::vector<std::string> target_notes(const TargetModel& target, const std::string& target_path);

}  // namespace keysmith
