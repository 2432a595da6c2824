// Soft region borders (docs/method.md, "Soft region borders"): the mixing
// matrix agrees with the direct sum it stands for, far inside its stated
// tolerance (1e-7 per entry), and keeps its rules: the 3-sigma cut-off, the
// 1e-6 drop, rows that sum to 1, the own region where no sample is near.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <utility>

#include "host/method/soft_borders.h"
#include "tests/support/synthetic_face.h"

namespace ks = keysmith;

namespace {

// Blocks of the grid: `columns` x `rows` regions by centroid.
ks::Regions blocks(const ks::Mesh& m, int columns, int rows) {
  ks::Regions r;
  r.count = columns * rows;
  r.source = "blocks";
  r.triangle_region.resize(m.F.rows());
  for (Eigen::Index i = 0; i < m.F.rows(); ++i) {
    const Eigen::RowVector3d c = (m.V.row(m.F(i, 0)) + m.V.row(m.F(i, 1)) + m.V.row(m.F(i, 2))) / 3.0;
    const int u = std::min(columns - 1, static_cast<int>((c(0) + 1) / 2 * columns)),
              v = std::min(rows - 1, static_cast<int>((c(1) + 1) / 2 * rows));
    r.triangle_region(i) = v * columns + u;
  }
  return r;
}

// The grid in blocks of regions and, 0.4 beyond its right edge, a speck: the
// grid shrunk 100 times, a region of its own. The speck's triangles weigh
// 1e-4 as much, so its share of the rows near it falls across the 1e-6 drop.
std::pair<ks::Mesh, ks::Regions> grid_and_speck(int n) {
  const ks::Mesh grid = ks::testing::dome_grid(n), small = ks::testing::dome_grid(5);
  ks::Mesh m;
  m.V.resize(grid.V.rows() + small.V.rows(), 3);
  m.V << grid.V, 0.01 * small.V;
  m.V.bottomRows(small.V.rows()).col(0).array() += 1.4;
  m.F.resize(grid.F.rows() + small.F.rows(), 3);
  m.F << grid.F, small.F.array() + static_cast<int>(grid.V.rows());
  const ks::Regions on_grid = blocks(grid, 4, 3);
  ks::Regions r = on_grid;
  r.count = on_grid.count + 1;
  r.triangle_region.resize(m.F.rows());
  r.triangle_region << on_grid.triangle_region, Eigen::VectorXi::Constant(small.F.rows(), on_grid.count);
  return {m, r};
}

// The direct sum, as first implemented: a Gaussian over every stride-th
// triangle within 3 sigma, entries below 1e-6 dropped, rows renormalised.
Eigen::MatrixXd direct_mixing(const ks::Mesh& mesh, const ks::Regions& regions, double radius, int samples,
                              int& dropped) {
  const Eigen::Index m = mesh.F.rows();
  Eigen::MatrixXd C(m, 3);
  Eigen::VectorXd area(m);
  for (Eigen::Index i = 0; i < m; ++i) {
    const Eigen::RowVector3d a = mesh.V.row(mesh.F(i, 0)), b = mesh.V.row(mesh.F(i, 1)), c = mesh.V.row(mesh.F(i, 2));
    C.row(i) = (a + b + c) / 3.0;
    area(i) = 0.5 * (b - a).cross(c - a).norm();
  }
  const Eigen::Index stride = std::max<Eigen::Index>(1, m / samples);
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(m, regions.count);
  for (Eigen::Index i = 0; i < m; ++i) {
    double total = 0;
    for (Eigen::Index j = 0; j < m; j += stride) {
      const double d2 = (C.row(i) - C.row(j)).squaredNorm();
      if (d2 > 9 * radius * radius) continue;
      const double g = area(j) * std::exp(-d2 / (2 * radius * radius));
      A(i, regions.triangle_region(j)) += g, total += g;
    }
    if (total > 0)
      A.row(i) /= total;
    else
      A(i, regions.triangle_region(i)) = 1;
    dropped += static_cast<int>((A.row(i).array() > 0 && A.row(i).array() <= 1e-6).count());
    A.row(i) = (A.row(i).array() > 1e-6).select(A.row(i), 0.0);
    A.row(i) /= A.row(i).sum();
  }
  return A;
}

}  // namespace

TEST(SoftBorder, MixingIsTheDirectSumWithinItsTolerance) {
  const auto [m, r] = grid_and_speck(41);  // 3,232 triangles: every 2nd is a sample
  // Radii where the 3-sigma cut-off keeps a few samples, about half, nearly
  // all (the diagonal is 3.3); with 3 samples most triangles have none near.
  struct Case {
    double radius;
    int samples;
  };
  int dropped = 0;
  for (const Case& c : {Case{0.05, 1500}, Case{0.3, 1500}, Case{1.0, 1500}, Case{0.3, 3}}) {
    const Eigen::MatrixXd direct = direct_mixing(m, r, c.radius, c.samples, dropped);
    const Eigen::MatrixXd A = Eigen::MatrixXd(ks::region_mixing(m.V, m.F, r, c.radius, c.samples));
    double worst = 0;
    for (Eigen::Index i = 0; i < A.rows(); ++i)
      for (Eigen::Index g = 0; g < A.cols(); ++g) {
        EXPECT_EQ(A(i, g) > 0, direct(i, g) > 0) << "radius " << c.radius << " triangle " << i << " region " << g;
        worst = std::max(worst, std::abs(A(i, g) - direct(i, g)));
      }
    EXPECT_LT(worst, 1e-10) << "radius " << c.radius;  // the contract is 1e-7
  }
  EXPECT_GT(dropped, 0);  // the drop rule was exercised
}

TEST(SoftBorder, RowsSumToOneAndAFarTriangleKeepsItsRegion) {
  const ks::Mesh m = ks::testing::dome_grid(31);
  const ks::Regions r = blocks(m, 3, 3);
  for (double radius : {0.02, 0.3}) {
    const auto A = ks::region_mixing(m.V, m.F, r, radius, 40);
    for (Eigen::Index i = 0; i < A.rows(); ++i) {
      double sum = 0;
      for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(A, i); it; ++it) {
        EXPECT_GT(it.value(), 0.0);
        sum += it.value();
      }
      EXPECT_NEAR(sum, 1.0, 1e-12) << i;
    }
  }
  // With 40 samples (every 45th triangle) and 3 sigma = 0.06, most triangles
  // see none and keep their own region alone.
  const auto A = ks::region_mixing(m.V, m.F, r, 0.02, 40);
  int alone = 0;
  for (Eigen::Index i = 0; i < A.rows(); ++i)
    alone += A.row(i).nonZeros() == 1 && A.coeff(i, r.triangle_region(i)) == 1.0;
  EXPECT_GT(alone, A.rows() / 2);
}

// One region: every triangle's row is that region at weight 1, whatever the
// border width, as the Gaussian mix of a single region would give.
TEST(SoftBorder, OneRegionMixesNothing) {
  const ks::Mesh m = ks::testing::dome_grid(9);
  const ks::Regions one = ks::single_region(static_cast<int>(m.F.rows()));
  for (double radius : {0.0, 0.3}) {
    const auto A = ks::region_mixing(m.V, m.F, one, radius, 40);
    ASSERT_EQ(A.cols(), 1);
    EXPECT_EQ(A.nonZeros(), m.F.rows());
    for (Eigen::Index i = 0; i < A.rows(); ++i) EXPECT_EQ(A.coeff(i, 0), 1.0) << i;
  }
}
