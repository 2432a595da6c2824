// Soft region borders (docs/method.md, "Soft region borders"): instead of
// every triangle taking its own region's weights, which can leave a visible
// crease where two regions' corrections differ, a triangle takes a Gaussian
// blend of the weights of the regions around it.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "host/io/regions.h"

namespace keysmith {

// Row-stochastic #F x #regions matrix A: triangle i uses weights A.row(i) * W
// (W #regions x P). radius <= 0 gives the hard assignment (one 1 per row).
// Otherwise A(i, r) is the area-weighted share of region r under a Gaussian of
// standard deviation `radius` (absolute units) centred on triangle i's
// centroid, evaluated on a deterministic subsample of about `samples`
// triangles, which bounds the cost on large meshes. Samples beyond 3 sigma do
// not count; entries below 1e-6 are dropped and the row renormalised. The
// Gaussian is a polynomial approximation of exp (relative error below 1e-11):
// entries are within 1e-10 of the sum with std::exp.
Eigen::SparseMatrix<double, Eigen::RowMajor> region_mixing(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F,
                                                           const Regions& regions, double radius, int samples = 1500);

}  // namespace keysmith
