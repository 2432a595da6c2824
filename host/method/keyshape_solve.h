// Solving one keyshape from its per-triangle gradients (docs/method.md §1 and
// §5): back-substitution of the factored normal equations A^T A X = A^T F,
// then each connected piece placed so that it follows a reference
// displacement (no drift from the neutral's place), then the relative
// residual of the energy. Plain transfer and the retarget both end here.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "compute/kernels.h"
#include "host/method/poisson_system.h"

namespace keysmith {

struct Keyshape {
  Eigen::MatrixXd X;    // #V x 3 welded positions
  double residual = 0;  // ||A X - F|| / ||F||, F projected on the triangles' planes
};

// `rhs` is A^T F (#V x 3) of `gradients` (F: one #F x 9 row per source
// triangle of `rows`); `V0` the rest positions and `rest` the frames the
// system was built on; `reference` (#V x 3) the displacement each piece's
// median should follow (anchor_translation).
Keyshape solve_keyshape(const PoissonSystem& system, const Eigen::MatrixXd& V0, const RestFrames& rest,
                        const TrianglePairs& rows, const Eigen::MatrixXd& rhs, const Eigen::MatrixXd& gradients,
                        const Eigen::MatrixXd& reference);

// The displacement a retargeted keyshape's pieces follow: the transfer's
// `carried` displacement plus the examples' corrections E_m = t_M - s_M
// blended with the shape's per-vertex weights `Wv` (#V x P), so that a training
// shape comes back with the artist's placement.
Eigen::MatrixXd blended_reference(const Eigen::MatrixXd& carried, const Eigen::MatrixXd& Wv,
                                  const std::vector<Eigen::MatrixXd>& E);

}  // namespace keysmith
