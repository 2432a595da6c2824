#include "host/method/poisson_system.h"

#include <Eigen/SparseCore>
#include <algorithm>
#include <string>

#include "compute/math/triangle_math.h"
#include "host/core/errors.h"
#include "host/core/mesh_ops.h"

namespace keysmith {

PoissonSystem::PoissonSystem(const Eigen::MatrixXd& V0, const RestFrames& rest, const TrianglePairs& pairs) : V0_(V0) {
  const int n = static_cast<int>(V0.rows());
  const Eigen::MatrixXi& F = rest.F;

  DisjointSets pieces(n);  // joined along the energy's triangles
  std::vector<uint8_t> touched(static_cast<size_t>(n), 0);
  for (int p = 0; p < pairs.rows(); ++p) {
    const int i = pairs.target[p];
    pieces.join(F(i, 0), F(i, 1));
    pieces.join(F(i, 0), F(i, 2));
    for (int c = 0; c < 3; ++c) touched[static_cast<size_t>(F(i, c))] = 1;
  }
  // The lowest vertex of each piece is its root (join keeps the smaller index)
  // and is held at rest; so is every vertex no row touches.
  piece_.resize(n);
  std::vector<int> piece_of_root(static_cast<size_t>(n), -1);
  free_index_.assign(static_cast<size_t>(n), -1);
  int unknowns = 0;
  for (int v = 0; v < n; ++v) {
    const int root = pieces.find(v);
    if (piece_of_root[static_cast<size_t>(root)] < 0) piece_of_root[static_cast<size_t>(root)] = piece_count_++;
    piece_(v) = piece_of_root[static_cast<size_t>(root)];
    if (root == v || !touched[static_cast<size_t>(v)])
      held_.push_back(v);
    else
      free_index_[static_cast<size_t>(v)] = unknowns++;
  }
  std::vector<int> held_index(static_cast<size_t>(n), -1);
  for (size_t h = 0; h < held_.size(); ++h) held_index[static_cast<size_t>(held_[h])] = static_cast<int>(h);

  // A^T A = sum over rows of G_i^T G_i with G_i's columns the operator vectors
  // g_c at the triangle's corners: entry (v_a, v_b) += g_a . g_b.
  std::vector<Eigen::Triplet<double>> free_free, free_held;
  free_free.reserve(static_cast<size_t>(pairs.rows()) * 9);
  for (int p = 0; p < pairs.rows(); ++p) {
    const int i = pairs.target[p];
    tri::Vec3 g[3];
    tri::gradient_operator(tri::unpack(rest.Vinv.row(i)), g[0], g[1], g[2]);
    for (int a = 0; a < 3; ++a) {
      const int ra = free_index_[static_cast<size_t>(F(i, a))];
      if (ra < 0) continue;
      for (int b = 0; b < 3; ++b) {
        const double k = g[a].dot(g[b]);
        const int vb = F(i, b);
        if (free_index_[static_cast<size_t>(vb)] >= 0)
          free_free.emplace_back(ra, free_index_[static_cast<size_t>(vb)], k);
        else
          free_held.emplace_back(ra, held_index[static_cast<size_t>(vb)], k);
      }
    }
  }
  Eigen::SparseMatrix<double> K(unknowns, unknowns);
  K.setFromTriplets(free_free.begin(), free_free.end());
  K_free_held_.resize(unknowns, static_cast<Eigen::Index>(held_.size()));
  K_free_held_.setFromTriplets(free_held.begin(), free_held.end());
  if (unknowns > 0) {
    ldlt_.compute(K);
    if (ldlt_.info() != Eigen::Success)
      throw NumericalError("the Poisson system (" + std::to_string(unknowns) +
                           " unknowns) could not be factored: the target mesh is degenerate");
  }
}

Eigen::MatrixXd PoissonSystem::solve(const Eigen::MatrixXd& rhs) const {
  const Eigen::Index n = V0_.rows();
  Eigen::MatrixXd held(static_cast<Eigen::Index>(held_.size()), 3);
  for (size_t h = 0; h < held_.size(); ++h) held.row(static_cast<Eigen::Index>(h)) = V0_.row(held_[h]);
  Eigen::MatrixXd b(K_free_held_.rows(), 3);
  for (Eigen::Index v = 0; v < n; ++v)
    if (free_index_[static_cast<size_t>(v)] >= 0) b.row(free_index_[static_cast<size_t>(v)]) = rhs.row(v);
  b -= K_free_held_ * held;
  Eigen::MatrixXd x = b.rows() > 0 ? Eigen::MatrixXd(ldlt_.solve(b)) : b;
  Eigen::MatrixXd X(n, 3);
  for (Eigen::Index v = 0; v < n; ++v) {
    const int f = free_index_[static_cast<size_t>(v)];
    if (f >= 0)
      X.row(v) = x.row(f);
    else
      X.row(v) = V0_.row(v);
  }
  return X;
}

double PoissonSystem::relative_residual(const Eigen::MatrixXd& X, const RestFrames& rest, const TrianglePairs& pairs,
                                        const Eigen::MatrixXd& gradients) const {
  double r2 = 0, f2 = 0;
  for (int p = 0; p < pairs.rows(); ++p) {
    const int i = pairs.target[p];
    tri::Vec3 g[3];
    tri::gradient_operator(tri::unpack(rest.Vinv.row(i)), g[0], g[1], g[2]);
    tri::Mat3 J = tri::Mat3::Zero();
    for (int c = 0; c < 3; ++c) J += X.row(rest.F(i, c)).transpose() * g[c].transpose();
    const tri::Vec3 nrm = rest.normal.row(i).transpose();
    const tri::Mat3 plane = tri::Mat3::Identity() - nrm * nrm.transpose();
    const tri::Mat3 Fp = tri::unpack(gradients.row(pairs.source[p])) * plane;
    r2 += (Fp - J).squaredNorm();
    f2 += Fp.squaredNorm();
  }
  return f2 > 0 ? std::sqrt(r2 / f2) : std::sqrt(r2);
}

void anchor_translation(Eigen::MatrixXd& X, const Eigen::MatrixXd& V0, const Eigen::MatrixXd& reference,
                        const Eigen::VectorXi& piece, int piece_count) {
  std::vector<std::vector<int>> members(static_cast<size_t>(piece_count));
  for (Eigen::Index v = 0; v < piece.size(); ++v) members[static_cast<size_t>(piece(v))].push_back(static_cast<int>(v));
  std::vector<double> values;
  for (const auto& verts : members) {
    if (verts.empty()) continue;
    for (int a = 0; a < 3; ++a) {
      values.clear();
      for (int v : verts) values.push_back(reference(v, a) - (X(v, a) - V0(v, a)));
      // Median; for an even count the mean of the two middle values, so that
      // median(-x) = -median(x) and a shape offset by t comes back exactly.
      const size_t mid = values.size() / 2;
      std::nth_element(values.begin(), values.begin() + static_cast<long>(mid), values.end());
      double shift = values[mid];
      if (values.size() % 2 == 0)
        shift = 0.5 * (shift + *std::max_element(values.begin(), values.begin() + static_cast<long>(mid)));
      for (int v : verts) X(v, a) += shift;
    }
  }
}

}  // namespace keysmith
