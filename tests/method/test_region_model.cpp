// The region model (docs/method.md §3) and soft borders: region vertex lists,
// the mixing of region weights onto triangles, the per-vertex share, the Gram
// matrices and the per-shape weight fit.
#include <gtest/gtest.h>

#include "compute/kernels.h"
#include "compute/math/vertex_share.h"
#include "host/method/region_model.h"
#include "host/method/soft_borders.h"
#include "host/method/target_model.h"
#include "tests/support/synthetic_face.h"

namespace ks = keysmith;

namespace {

// Left (x < 0) and right halves of a mesh's triangles.
ks::Regions halves(const ks::Mesh& m) {
  ks::Regions r;
  r.count = 2;
  r.source = "halves";
  r.triangle_region.resize(m.F.rows());
  for (Eigen::Index i = 0; i < m.F.rows(); ++i) {
    double x = 0;
    for (int c = 0; c < 3; ++c) x += m.V(m.F(i, c), 0);
    r.triangle_region(i) = x < 0 ? 0 : 1;
  }
  return r;
}

double row_sum(const Eigen::SparseMatrix<double, Eigen::RowMajor>& A, Eigen::Index i) {
  double s = 0;
  for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(A, i); it; ++it) s += it.value();
  return s;
}

}  // namespace

TEST(RegionModel, BorderVerticesBelongToBothRegionsInIncreasingOrder) {
  const ks::Mesh m = ks::testing::dome_grid(7);
  const ks::Regions r = halves(m);
  const ks::RegionVertices rv = ks::region_vertices(r, m.F);
  ASSERT_EQ(rv.regions(), 2);
  std::vector<int> count(static_cast<size_t>(m.V.rows()), 0);
  for (int g = 0; g < 2; ++g) {
    EXPECT_TRUE(std::is_sorted(rv.vertex.begin() + rv.offset[g], rv.vertex.begin() + rv.offset[g + 1]));
    for (int e = rv.offset[g]; e < rv.offset[g + 1]; ++e) ++count[static_cast<size_t>(rv.vertex[e])];
  }
  // The middle column x = 0 is the border: in both lists; every other vertex in one.
  for (Eigen::Index v = 0; v < m.V.rows(); ++v) EXPECT_EQ(count[v], std::abs(m.V(v, 0)) < 1e-12 ? 2 : 1) << v;
}

TEST(RegionModel, HardBordersAreTheTrianglesOwnRegion) {
  const ks::Mesh m = ks::testing::dome_grid(7);
  const ks::Regions r = halves(m);
  const auto A = ks::region_mixing(m.V, m.F, r, 0.0);
  for (Eigen::Index i = 0; i < m.F.rows(); ++i) {
    EXPECT_EQ(A.row(i).nonZeros(), 1);
    EXPECT_EQ(A.coeff(i, r.triangle_region(i)), 1.0);
  }
}

TEST(RegionModel, SoftMixingRowsSumToOneAndFavourTheOwnRegion) {
  const ks::Mesh m = ks::testing::dome_grid(9);
  const ks::Regions r = halves(m);
  const auto A = ks::region_mixing(m.V, m.F, r, 0.3);
  for (Eigen::Index i = 0; i < m.F.rows(); ++i) {
    EXPECT_NEAR(row_sum(A, i), 1.0, 1e-12);
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(A, i); it; ++it) EXPECT_GE(it.value(), 0.0);
  }
  // A triangle at the far left takes mostly the left region's weights; the
  // mix is symmetric across the border (the mesh is mirror symmetric in x).
  const Eigen::Index far_left = 0;  // cell (0, 0)
  EXPECT_GT(A.coeff(far_left, 0), 0.9);
}

TEST(RegionModel, VertexShareRowsSumToOne) {
  const ks::Mesh m = ks::testing::dome_grid(6);
  const auto S = ks::vertex_triangle_share(m.F, m.V.rows());
  for (Eigen::Index v = 0; v < m.V.rows(); ++v) EXPECT_NEAR(row_sum(S, v), 1.0, 1e-15);
}

TEST(RegionModel, GramIsBTransposeBPerRegionAndTheFitRecoversAnExample) {
  ks::BlendshapeSet target;
  target.neutral = ks::testing::dome_grid(9);
  const Eigen::MatrixXd& V = target.neutral.V;
  const ks::TargetModel tm = ks::prepare_target(target);
  const ks::Regions r = halves(target.neutral);
  const std::vector<Eigen::MatrixXd> B = {ks::testing::bump(V, -0.5, 0.0, 0.4, {0, 0.1, 0.05}),
                                          ks::testing::bump(V, 0.5, 0.2, 0.4, {0.08, 0, 0.02}),
                                          ks::testing::bump(V, 0.0, -0.5, 0.5, {0, -0.05, 0.1})};
  auto cpu = ks::make_reference_backend();
  ks::StageClock clock;
  const ks::RegionModel model = ks::build_region_model(r, tm, B, {0, 1, 2}, 0.0, false, clock);
  ASSERT_EQ(model.examples(), 3);
  for (int g = 0; g < 2; ++g) {
    Eigen::MatrixXd direct = Eigen::MatrixXd::Zero(3, 3);
    for (int e = model.vertices.offset[g]; e < model.vertices.offset[g + 1]; ++e) {
      const int v = model.vertices.vertex[e];
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) direct(a, b) += B[a].row(v).dot(B[b].row(v));
    }
    EXPECT_LT((model.gram[g] - direct).cwiseAbs().maxCoeff(), 1e-14 * direct.cwiseAbs().maxCoeff());
    EXPECT_LT((model.gram[g] - model.gram[g].transpose()).cwiseAbs().maxCoeff(), 1e-15);
  }
  // A shape that is exactly 0.6 of example 1, which moves the right half
  // (region 1): there the weight is 0.6 on it and none on the others, up to
  // the ridge's pull (1e-4 of the mean Gram diagonal against example 1's own,
  // a relative shrink of about 1e-4), and nothing is left unexplained. In the
  // left half example 1 barely moves, so the ridge shrinks its weight more
  // (by design: a weight on an example that does not move a region goes to
  // zero), but the fit residual stays below (ridge / G_11)^2 = 1e-4 there.
  const ks::RegionSums sums = ks::region_sums(model, 0.6 * B[1]);
  // The host's sums are the reference backend's.
  const auto reference = cpu->region_sums(model.vertices, B, {0.6 * B[1]});
  EXPECT_LT((sums.Btv - reference[0].Btv).cwiseAbs().maxCoeff(), 1e-15 * reference[0].Btv.cwiseAbs().maxCoeff());
  EXPECT_LT((sums.vtv - reference[0].vtv).cwiseAbs().maxCoeff(), 1e-15 * reference[0].vtv.cwiseAbs().maxCoeff());
  const ks::ShapeWeights w = ks::fit_shape_weights(model, sums, -1, ks::WeightSolve::bounded);
  EXPECT_NEAR(w.W(1, 1), 0.6, 1e-3);
  EXPECT_NEAR(w.W(1, 0), 0.0, 1e-3);
  EXPECT_NEAR(w.W(1, 2), 0.0, 1e-3);
  EXPECT_LT(w.fit(1), 1e-6);
  EXPECT_LT(w.fit(0), 1e-4);
  EXPECT_TRUE(w.far_regions.empty());
  // Hard borders: each triangle takes its region's row.
  const Eigen::MatrixXd W_triangle = ks::triangle_weights(model, w.W);
  for (Eigen::Index i = 0; i < target.neutral.F.rows(); ++i)
    EXPECT_EQ(W_triangle.row(i), w.W.row(r.triangle_region(i)));
  // A training expression takes its example alone, whatever its sums say.
  const ks::ShapeWeights own = ks::fit_shape_weights(model, sums, 2, ks::WeightSolve::bounded);
  EXPECT_EQ(own.W.col(2).sum(), 2.0);
  EXPECT_EQ(own.W.col(0).sum() + own.W.col(1).sum(), 0.0);
}

TEST(RegionModel, AShapeUnlikeEveryExampleIsFarFromThem) {
  ks::BlendshapeSet target;
  target.neutral = ks::testing::dome_grid(9);
  const Eigen::MatrixXd& V = target.neutral.V;
  const ks::TargetModel tm = ks::prepare_target(target);
  const ks::Regions r = halves(target.neutral);
  // The only example moves along x; the shape moves along z.
  const std::vector<Eigen::MatrixXd> B = {ks::testing::bump(V, 0.0, 0.0, 0.6, {0.1, 0, 0})};
  ks::StageClock clock;
  const ks::RegionModel model = ks::build_region_model(r, tm, B, {0}, 0.0, false, clock);
  const ks::RegionSums sums = ks::region_sums(model, ks::testing::bump(V, 0.0, 0.0, 0.6, {0, 0, 0.1}));
  const ks::ShapeWeights w = ks::fit_shape_weights(model, sums, -1, ks::WeightSolve::bounded);
  EXPECT_EQ(w.far_regions, (std::vector<int>{0, 1}));
  EXPECT_NEAR(w.far_motion_share, 1.0, 1e-12);
}
