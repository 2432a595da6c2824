#include "host/method/poisson_system.h"

#include <Eigen/SparseCore>
#include <algorithm>
#include <atomic>
#include <future>
#include <string>

#include "compute/math/triangle_math.h"
#include "host/core/errors.h"
#include "host/core/mesh_ops.h"

namespace keysmith {

PoissonSystem::PoissonSystem(const Eigen::MatrixXd& V0, const RestFrames& rest, const TrianglePairs& pairs) : V0_(V0) {
  axes_ = keysmith::principal_axes(V0);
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
  free_vertex_.resize(static_cast<size_t>(unknowns));
  for (int v = 0; v < n; ++v)
    if (free_index_[static_cast<size_t>(v)] >= 0)
      free_vertex_[static_cast<size_t>(free_index_[static_cast<size_t>(v)])] = v;
  piece_start_.assign(static_cast<size_t>(piece_count_) + 1, 0);
  for (int v = 0; v < n; ++v) ++piece_start_[static_cast<size_t>(piece_(v)) + 1];
  for (int q = 0; q < piece_count_; ++q) piece_start_[q + 1] += piece_start_[q];
  piece_vertex_.resize(static_cast<size_t>(n));
  std::vector<int> fill(piece_start_.begin(), piece_start_.end() - 1);
  for (int v = 0; v < n; ++v) piece_vertex_[static_cast<size_t>(fill[static_cast<size_t>(piece_(v))]++)] = v;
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
  // The factorisation is serial (Eigen's simplicial LDL^T): it runs on a
  // thread of its own while the caller goes on with the rest of a job's set-up
  // (mirror map, regions), and the first solve waits for it.
  factored_ = std::async(std::launch::async, [this, K = std::move(K), unknowns] { factor(K, unknowns); }).share();
}

namespace {
std::atomic<int> factored_systems{0};
}

int PoissonSystem::factorisations() { return factored_systems.load(); }

void PoissonSystem::factor(const Eigen::SparseMatrix<double>& K, int unknowns) {
  if (unknowns > 0) {
    ++factored_systems;
    ldlt_.compute(K);
    if (ldlt_.info() != Eigen::Success)
      throw NumericalError("the Poisson system (" + std::to_string(unknowns) +
                           " unknowns) could not be factored: the target mesh is degenerate");
    const auto& L = ldlt_.matrixL().nestedExpression();
    L_start_.assign(1, 0);
    for (int j = 0; j < unknowns; ++j) {
      for (Eigen::SparseMatrix<double>::InnerIterator it(L, j); it; ++it)
        if (it.row() != j) L_row_.push_back(static_cast<int>(it.row())), L_value_.push_back(it.value());
      L_start_.push_back(static_cast<int>(L_row_.size()));
    }
    // vectorD() returns a copy: take it once.
    const Eigen::VectorXd D = ldlt_.vectorD();
    D_inverse_.resize(static_cast<size_t>(unknowns));
    for (int j = 0; j < unknowns; ++j) D_inverse_[static_cast<size_t>(j)] = 1.0 / D(j);
    // Eigen's solve computes P b, so unknown u sits at row P(u) of the factor.
    order_.resize(static_cast<size_t>(unknowns));
    const auto& P = ldlt_.permutationP().indices();
    for (int u = 0; u < unknowns; ++u) order_[static_cast<size_t>(P.size() > 0 ? P(u) : u)] = u;
  }
}

void PoissonSystem::wait() const { factored_.get(); }

PoissonSystem::~PoissonSystem() {
  if (factored_.valid()) factored_.wait();
}

namespace {

// L D L^T Y = B in place for the `width` columns of the row-major block Y
// (#unknowns x width), rows in the factor's order: forward substitution, the
// diagonal, backward substitution. Each entry of L is read once for all
// columns, which is what makes many columns at a time cheap.
template <int width>
void ldlt_solve_block(const std::vector<int>& start, const std::vector<int>& row, const std::vector<double>& value,
                      const std::vector<double>& D_inverse, double* Y) {
  const int n = static_cast<int>(D_inverse.size());
  for (int j = 0; j < n; ++j) {
    const double* yj = Y + static_cast<size_t>(j) * width;
    for (int e = start[static_cast<size_t>(j)]; e < start[static_cast<size_t>(j) + 1]; ++e) {
      double* yi = Y + static_cast<size_t>(row[static_cast<size_t>(e)]) * width;
      const double l = value[static_cast<size_t>(e)];
      for (int c = 0; c < width; ++c) yi[c] -= l * yj[c];
    }
  }
  for (int j = 0; j < n; ++j) {
    double* yj = Y + static_cast<size_t>(j) * width;
    const double d = D_inverse[static_cast<size_t>(j)];
    for (int c = 0; c < width; ++c) yj[c] *= d;
  }
  for (int j = n - 1; j >= 0; --j) {
    double* yj = Y + static_cast<size_t>(j) * width;
    for (int e = start[static_cast<size_t>(j)]; e < start[static_cast<size_t>(j) + 1]; ++e) {
      const double* yi = Y + static_cast<size_t>(row[static_cast<size_t>(e)]) * width;
      const double l = value[static_cast<size_t>(e)];
      for (int c = 0; c < width; ++c) yj[c] -= l * yi[c];
    }
  }
}

// Shapes per pass through the factor: 8 shapes (24 columns) measured fastest
// on the full ICT head (wider blocks leave the cache), and a column's result
// does not depend on the other columns of its block.
constexpr int kShapesPerBlock = 8;

}  // namespace

void PoissonSystem::solve_displacements(std::vector<Eigen::MatrixXd>& rhs) const {
  wait();
  const Eigen::Index n = V0_.rows();
  const int unknowns = static_cast<int>(order_.size());
  constexpr int width = 3 * kShapesPerBlock;
  std::vector<double> Y(static_cast<size_t>(unknowns) * width);
  for (size_t first = 0; first < rhs.size(); first += kShapesPerBlock) {
    const size_t count = std::min<size_t>(kShapesPerBlock, rhs.size() - first);
    for (int r = 0; r < unknowns; ++r) {
      const Eigen::Index v = free_vertex_[static_cast<size_t>(order_[static_cast<size_t>(r)])];
      double* y = &Y[static_cast<size_t>(r) * width];
      for (size_t k = 0; k < count; ++k) {
        const Eigen::MatrixXd& b = rhs[first + k];
        for (int a = 0; a < 3; ++a) y[3 * k + static_cast<size_t>(a)] = b(v, a);
      }
      // Unused columns of a partial block are zero and stay zero.
      for (size_t c = 3 * count; c < width; ++c) y[c] = 0.0;
    }
    if (unknowns > 0) ldlt_solve_block<width>(L_start_, L_row_, L_value_, D_inverse_, Y.data());
    for (size_t k = 0; k < count; ++k) {
      Eigen::MatrixXd& D = rhs[first + k];
      D.resize(n, 3);
      for (const int h : held_) D.row(h).setZero();
      for (int r = 0; r < unknowns; ++r) {
        const Eigen::Index v = free_vertex_[static_cast<size_t>(order_[static_cast<size_t>(r)])];
        for (int a = 0; a < 3; ++a) D(v, a) = Y[static_cast<size_t>(r) * width + 3 * k + static_cast<size_t>(a)];
      }
    }
  }
}

Eigen::MatrixXd PoissonSystem::solve(const Eigen::MatrixXd& rhs) const {
  wait();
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

void anchor_displacement(Eigen::MatrixXd& D, const Eigen::MatrixXd& reference, const PoissonSystem& system,
                         std::vector<double>& values) {
  const std::vector<int>& start = system.piece_start();
  const std::vector<int>& vertex = system.piece_vertex();
  const Eigen::Matrix3d& axes = system.principal_axes();
  for (size_t q = 0; q + 1 < start.size(); ++q) {
    const int first = start[q], last = start[q + 1];
    if (first == last) continue;
    // reference - D along each axis, for the piece's vertices: three runs of
    // `count` values, gathered in one pass.
    const auto count = static_cast<size_t>(last - first);
    values.resize(3 * count);
    // Scalar code: Eigen's row-times-matrix on a column-major dynamic matrix
    // costs several times the medians themselves.
    for (int e = first; e < last; ++e) {
      const int v = vertex[e];
      const double r0 = reference(v, 0) - D(v, 0), r1 = reference(v, 1) - D(v, 1), r2 = reference(v, 2) - D(v, 2);
      const size_t i = static_cast<size_t>(e - first);
      for (int a = 0; a < 3; ++a) values[a * count + i] = r0 * axes(0, a) + r1 * axes(1, a) + r2 * axes(2, a);
    }
    Eigen::RowVector3d shift = Eigen::RowVector3d::Zero();
    for (int a = 0; a < 3; ++a) {
      // Median; for an even count the mean of the two middle values, so that
      // median(-x) = -median(x) (either sign of an axis gives one shift) and
      // a shape offset by t comes back exactly.
      const auto run = values.begin() + static_cast<long>(a * count);
      const auto mid = run + static_cast<long>(count / 2);
      std::nth_element(run, mid, run + static_cast<long>(count));
      double median = *mid;
      if (count % 2 == 0) median = 0.5 * (median + *std::max_element(run, mid));
      shift += median * axes.col(a).transpose();
    }
    for (int e = first; e < last; ++e) {
      const int v = vertex[e];
      D(v, 0) += shift(0), D(v, 1) += shift(1), D(v, 2) += shift(2);
    }
  }
}

}  // namespace keysmith
