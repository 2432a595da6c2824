#include "host/method/soft_borders.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <vector>

#include "compute/math/parallel_for.h"

namespace keysmith {

Eigen::SparseMatrix<double, Eigen::RowMajor> region_mixing(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F,
                                                           const Regions& regions, double radius, int samples) {
  const Eigen::Index m = F.rows();
  Eigen::SparseMatrix<double, Eigen::RowMajor> A(m, regions.count);
  std::vector<Eigen::Triplet<double>> entries;
  if (!(radius > 0)) {
    for (Eigen::Index i = 0; i < m; ++i) entries.emplace_back(static_cast<int>(i), regions.triangle_region(i), 1.0);
    A.setFromTriplets(entries.begin(), entries.end());
    return A;
  }
  Eigen::MatrixXd C(m, 3);
  Eigen::VectorXd area(m);
  for (Eigen::Index i = 0; i < m; ++i) {
    const Eigen::RowVector3d a = V.row(F(i, 0)), b = V.row(F(i, 1)), c = V.row(F(i, 2));
    C.row(i) = (a + b + c) / 3.0;
    area(i) = 0.5 * (b - a).cross(c - a).norm();
  }
  // Every stride-th triangle stands for its neighbours; the stride keeps the
  // result deterministic and the sample spread evenly over the mesh order.
  const Eigen::Index stride = std::max<Eigen::Index>(1, m / std::max(1, samples));
  std::vector<Eigen::Index> sample;
  for (Eigen::Index j = 0; j < m; j += stride) sample.push_back(j);
  const double inv = 1.0 / (2.0 * radius * radius), cutoff2 = 9.0 * radius * radius;  // 3 sigma

  Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(m, regions.count);
  parallel_for(m, [&](long i) {
    double total = 0;
    for (Eigen::Index j : sample) {
      const double d2 = (C.row(i) - C.row(j)).squaredNorm();
      if (d2 > cutoff2) continue;
      const double g = area(j) * std::exp(-d2 * inv);
      dense(i, regions.triangle_region(j)) += g;
      total += g;
    }
    if (total > 0)
      dense.row(i) /= total;
    else
      dense(i, regions.triangle_region(i)) = 1.0;  // nothing sampled nearby: keep its own region
  });
  for (Eigen::Index i = 0; i < m; ++i)
    for (int r = 0; r < regions.count; ++r)
      if (dense(i, r) > 1e-6) entries.emplace_back(static_cast<int>(i), r, dense(i, r));
  A.setFromTriplets(entries.begin(), entries.end());
  // Renormalise after dropping the negligible entries.
  for (Eigen::Index i = 0; i < m; ++i) {
    double s = 0;
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(A, i); it; ++it) s += it.value();
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(A, i); it; ++it) it.valueRef() /= s;
  }
  return A;
}

}  // namespace keysmith
