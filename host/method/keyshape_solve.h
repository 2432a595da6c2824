// Solving keyshapes from their right-hand sides (docs/method.md §1 and §5), a
// batch at a time, in displacement form (compute/chains.h): back-substitution
// of the factored normal equations for each shape's displacement D from the
// rest positions, then each connected piece shifted so that it follows a
// reference displacement (no drift from the neutral's place). Plain transfer
// and the retarget both end here. The relative residual of the energy is a
// report, measured on a sample of the energy's rows.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <vector>

#include "compute/kernels.h"
#include "compute/math/triangle_math.h"
#include "host/method/poisson_system.h"

namespace keysmith {

// Replaces each rhs[k] (A^T (F - I), #V x 3) by the displacement D it solves
// for, then anchors every piece of D to references[k] (#V x 3). Parallel over
// groups of shapes; the result of a shape depends on nothing else in the batch.
void solve_keyshapes(const PoissonSystem& system, std::vector<Eigen::MatrixXd>& rhs,
                     const std::vector<Eigen::MatrixXd>& references);

// The gradient an energy row asks of its target triangle: F(p) for row p.
using RowGradient = std::function<tri::Mat3(int row)>;

// Relative residual ||A X - F|| / ||F|| of positions X (#V x 3) over the rows
// of the energy, F's rows projected on their target triangle's plane (the part
// the energy can match). `samples` > 0 measures every k-th row only, k chosen
// so that about that many rows count (a report, not a check: the fixed stride
// keeps it deterministic); 0 measures every row.
double relative_residual(const RestFrames& target, const TrianglePairs& rows, const Eigen::MatrixXd& X,
                         const RowGradient& F, int samples = 0);

// The displacement a retargeted keyshape's pieces follow: the transfer's
// displacement `transferred` plus the examples' corrections E_m = t_M - s_M
// blended with the shape's per-vertex weights `Wv` (#V x P), so that a training
// shape comes back with the artist's placement.
Eigen::MatrixXd blended_reference(const Eigen::MatrixXd& transferred, const Eigen::MatrixXd& Wv,
                                  const std::vector<Eigen::MatrixXd>& E);

}  // namespace keysmith
