// The factored Poisson system and the keyshape solve (docs/method.md §1, §5):
// gradients of a rigid motion come back as that motion exactly, separate
// pieces are placed independently, and the residual measures integrability.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "compute/kernels.h"
#include "host/method/keyshape_solve.h"
#include "host/method/poisson_system.h"
#include "host/method/target_model.h"
#include "tests/support/synthetic_face.h"

namespace ks = keysmith;

namespace {

// Double-precision back-substitution of a well-conditioned grid: 1e-10 of the
// mesh size is far above its rounding (about 1e-13) and far below any error
// the solve could make.
constexpr double kExact = 1e-10;

Eigen::MatrixXd rigid(const Eigen::MatrixXd& V, const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  return ((R * V.transpose()).colwise() + t).transpose();
}

struct Keyshape {
  Eigen::MatrixXd X;
  double residual;
};

// The keyshape whose gradients are J (#F x 9, one per row's source triangle
// = target triangle) on the rest mesh (V0, rest), through the reference
// kernels in displacement form: A^T (J - I), solved, anchored to `reference`.
Keyshape solve_gradients(const ks::PoissonSystem& system, const Eigen::MatrixXd& V0, const ks::RestFrames& rest,
                         const ks::TrianglePairs& rows, Eigen::MatrixXd J, const Eigen::MatrixXd& reference) {
  auto cpu = ks::make_reference_backend();
  const Eigen::MatrixXd gradients = J;
  for (Eigen::Index i = 0; i < J.rows(); ++i) J(i, 0) -= 1, J(i, 4) -= 1, J(i, 8) -= 1;
  std::vector<Eigen::MatrixXd> D = cpu->gradient_rhs(rest, rows, {J});
  ks::solve_keyshapes(system, D, {reference});
  Keyshape k{V0 + D[0], 0};
  k.residual = ks::relative_residual(rest, rows, k.X, [&](int p) { return ks::tri::unpack(gradients.row(rows.source[p])); });
  return k;
}

// The keyshape of shape X (its own gradients).
Keyshape solve_shape(const ks::PoissonSystem& system, const Eigen::MatrixXd& V0, const ks::RestFrames& rest,
                     const ks::TrianglePairs& rows, const Eigen::MatrixXd& X, const Eigen::MatrixXd& reference) {
  return solve_gradients(system, V0, rest, rows, ks::make_reference_backend()->deformation_gradients(rest, {X})[0],
                         reference);
}

}  // namespace

TEST(PoissonSystem, RestGradientsGiveTheRestShape) {
  const ks::Mesh m = ks::testing::dome_grid(9);
  const ks::RestFrames rest = ks::compute_rest_frames(m.V, m.F);
  const ks::TrianglePairs rows = ks::identity_pairs(rest, static_cast<int>(m.V.rows()));
  const ks::PoissonSystem system(m.V, rest, rows);
  const Keyshape k = solve_shape(system, m.V, rest, rows, m.V, Eigen::MatrixXd::Zero(m.V.rows(), 3));
  EXPECT_LT((k.X - m.V).cwiseAbs().maxCoeff(), kExact);
  EXPECT_LT(k.residual, kExact);
  EXPECT_EQ(system.piece_count(), 1);
}

TEST(PoissonSystem, ARigidMotionComesBackExactly) {
  const ks::Mesh m = ks::testing::dome_grid(11);
  const ks::RestFrames rest = ks::compute_rest_frames(m.V, m.F);
  const ks::TrianglePairs rows = ks::identity_pairs(rest, static_cast<int>(m.V.rows()));
  const ks::PoissonSystem system(m.V, rest, rows);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::MatrixXd X = rigid(m.V, R, Eigen::Vector3d(0.3, -0.2, 0.5));
  // The reference is the motion itself: the median anchor then puts the
  // piece where the motion does, translation included.
  const Keyshape k = solve_shape(system, m.V, rest, rows, X, X - m.V);
  EXPECT_LT((k.X - X).cwiseAbs().maxCoeff(), kExact);
  EXPECT_LT(k.residual, kExact);
}

TEST(PoissonSystem, SeparatePiecesArePlacedIndependently) {
  // Two copies of a grid side by side, sharing no vertex: two pieces.
  const ks::Mesh a = ks::testing::dome_grid(6);
  ks::Mesh m;
  m.V.resize(2 * a.V.rows(), 3);
  m.V << a.V, a.V.rowwise() + Eigen::RowVector3d(3, 0, 0);
  m.F.resize(2 * a.F.rows(), 3);
  m.F << a.F, a.F.array() + static_cast<int>(a.V.rows());
  const ks::RestFrames rest = ks::compute_rest_frames(m.V, m.F);
  const ks::TrianglePairs rows = ks::identity_pairs(rest, static_cast<int>(m.V.rows()));
  const ks::PoissonSystem system(m.V, rest, rows);
  ASSERT_EQ(system.piece_count(), 2);
  EXPECT_NE(system.piece()(0), system.piece()(a.V.rows()));
  // The second piece moves by t; the first stays. Gradients alone cannot say
  // where a piece is: the reference does, per piece.
  Eigen::MatrixXd X = m.V;
  const Eigen::RowVector3d t(0.1, 0.4, -0.2);
  X.bottomRows(a.V.rows()).rowwise() += t;
  const Keyshape k = solve_shape(system, m.V, rest, rows, X, X - m.V);
  EXPECT_LT((k.X - X).cwiseAbs().maxCoeff(), kExact);
  EXPECT_LT((k.X.topRows(a.V.rows()) - a.V).cwiseAbs().maxCoeff(), kExact);
}

TEST(PoissonSystem, ResidualIsZeroForIntegrableGradientsOnly) {
  const ks::Mesh m = ks::testing::dome_grid(9);
  const ks::RestFrames rest = ks::compute_rest_frames(m.V, m.F);
  const ks::TrianglePairs rows = ks::identity_pairs(rest, static_cast<int>(m.V.rows()));
  const ks::PoissonSystem system(m.V, rest, rows);
  auto cpu = ks::make_reference_backend();
  const Eigen::MatrixXd X = m.V + ks::testing::bump(m.V, 0.2, 0.1, 0.4, {0.1, 0.05, 0.2});
  Eigen::MatrixXd J = cpu->deformation_gradients(rest, {X})[0];
  // Every triangle's gradient is that of one shape: integrable.
  const Keyshape exact = solve_gradients(system, m.V, rest, rows, J, X - m.V);
  EXPECT_LT(exact.residual, kExact);
  EXPECT_LT((exact.X - X).cwiseAbs().maxCoeff(), kExact);
  // Scaling one triangle's gradient makes the field non-integrable: no shape
  // has it, and the residual says so.
  J.row(5) *= 2.0;
  const Keyshape bent = solve_gradients(system, m.V, rest, rows, J, X - m.V);
  EXPECT_GT(bent.residual, 1e-3);
}

TEST(KeyshapeSolve, BlendedReferenceAddsEachExamplesCorrectionByItsWeight) {
  const Eigen::MatrixXd carried = Eigen::MatrixXd::Constant(4, 3, 1.0);
  const std::vector<Eigen::MatrixXd> E = {Eigen::MatrixXd::Constant(4, 3, 10.0),
                                          Eigen::MatrixXd::Constant(4, 3, 100.0)};
  Eigen::MatrixXd Wv(4, 2);
  Wv << 1, 0, 0, 1, 0.5, 0.5, 0, 0;
  const Eigen::MatrixXd ref = ks::blended_reference(carried, Wv, E);
  EXPECT_DOUBLE_EQ(ref(0, 0), 11.0);
  EXPECT_DOUBLE_EQ(ref(1, 1), 101.0);
  EXPECT_DOUBLE_EQ(ref(2, 2), 56.0);
  EXPECT_DOUBLE_EQ(ref(3, 0), 1.0);
}

TEST(TargetModel, WeldsSeamCopiesAndFactorsOnce) {
  // A grid cut along its middle column as a UV seam: the cells right of the
  // cut use copies of that column's vertices. Unwelded it is two pieces; the
  // weld closes the seam, so the solve sees one.
  const int n = 5, seam = 2;
  const ks::Mesh g = ks::testing::dome_grid(n);
  Eigen::MatrixXd V(g.V.rows() + n, 3);
  V << g.V, Eigen::MatrixXd::Zero(n, 3);
  for (int j = 0; j < n; ++j) V.row(g.V.rows() + j) = g.V.row(j * n + seam);
  Eigen::MatrixXi F = g.F;
  for (Eigen::Index t = 0; t < F.rows(); ++t)
    if ((t / 2) % (n - 1) >= seam)
      for (int c = 0; c < 3; ++c)
        if (F(t, c) % n == seam) F(t, c) = static_cast<int>(g.V.rows()) + F(t, c) / n;
  ks::BlendshapeSet set;
  set.neutral.V = V;
  set.neutral.F = F;
  const ks::RestFrames unwelded = ks::compute_rest_frames(V, F);
  EXPECT_EQ(ks::PoissonSystem(V, unwelded, ks::identity_pairs(unwelded, static_cast<int>(V.rows()))).piece_count(), 2);
  const ks::TargetModel model = ks::prepare_target(set);
  EXPECT_EQ(model.weld.merged_count(), n);
  EXPECT_EQ(model.identity_system->piece_count(), 1);
  EXPECT_NEAR(model.diagonal, ks::bounding_box_diagonal(V), 1e-15);
  const auto notes = ks::target_notes(model, "t.glb");
  ASSERT_FALSE(notes.empty());
  EXPECT_NE(notes.front().find("welded 5 coincident vertices"), std::string::npos);
}
