// Each vertex's share of its incident triangles: the operator that turns
// per-triangle values into per-vertex means (the chains' per-vertex weights,
// compute/chains.h). Shared by the backends and their tests.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <vector>

namespace keysmith {

// #V x #F, row v holding 1 / degree(v) at each triangle of v (rows sum to 1;
// a vertex in no triangle has an empty row). Entries are summed in triangle
// order, so the result is the same however it is used.
inline Eigen::SparseMatrix<double, Eigen::RowMajor> vertex_triangle_share(const Eigen::MatrixXi& F,
                                                                          Eigen::Index vertex_count) {
  std::vector<int> degree(static_cast<size_t>(vertex_count), 0);
  for (Eigen::Index i = 0; i < F.rows(); ++i)
    for (int c = 0; c < 3; ++c) ++degree[static_cast<size_t>(F(i, c))];
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(static_cast<size_t>(F.rows()) * 3);
  for (Eigen::Index i = 0; i < F.rows(); ++i)
    for (int c = 0; c < 3; ++c)
      entries.emplace_back(F(i, c), static_cast<int>(i), 1.0 / degree[static_cast<size_t>(F(i, c))]);
  Eigen::SparseMatrix<double, Eigen::RowMajor> S(vertex_count, F.rows());
  S.setFromTriplets(entries.begin(), entries.end());
  return S;
}

}  // namespace keysmith
