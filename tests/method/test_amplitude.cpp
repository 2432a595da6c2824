// The per-vertex amplitude (host/method/amplitude.h): its facts on a domed
// grid, and what it does in a retarget.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>
#include <vector>

#include "host/core/mesh.h"
#include "host/method/amplitude.h"
#include "tests/support/synthetic_face.h"

namespace ks = keysmith;

namespace {

// Two grids side by side, the second one apart (no triangle joins them), and
// two examples whose transfer moves the first grid only.
struct Scene {
  Eigen::MatrixXd V;
  Eigen::MatrixXi F;
  std::vector<Eigen::MatrixXd> transferred;
  int first_piece = 0;  // vertices [0, first_piece) are the moved grid
};

Scene two_pieces() {
  const ks::Mesh g = ks::testing::dome_grid(12);
  Scene s;
  s.first_piece = static_cast<int>(g.V.rows());
  s.V.resize(2 * g.V.rows(), 3);
  s.V << g.V, g.V.rowwise() + Eigen::RowVector3d(3.0, 0.0, 0.0);
  s.F.resize(2 * g.F.rows(), 3);
  s.F << g.F, g.F.array() + s.first_piece;
  for (const Eigen::Vector3d d : {Eigen::Vector3d(0.0, 0.0, 0.2), Eigen::Vector3d(0.1, -0.1, 0.0)}) {
    Eigen::MatrixXd D = Eigen::MatrixXd::Zero(s.V.rows(), 3);
    D.topRows(s.first_piece) = ks::testing::bump(g.V, 0.2, -0.1, 0.6, d);
    s.transferred.push_back(D);
  }
  return s;
}

}  // namespace

TEST(Amplitude, ExamplesThatAreThePlainTransferTeachNoAmplitude) {
  const Scene s = two_pieces();
  const ks::AmplitudeModel m = ks::build_amplitude_model(s.V, s.F, ks::bounding_box_diagonal(s.V), s.transferred, s.transferred);
  EXPECT_LT((m.alpha.array() - 1.0).abs().maxCoeff(), 1e-12);
  EXPECT_NEAR(m.global, 1.0, 1e-12);
}

TEST(Amplitude, TheScaleLiesBetweenTheExamplesAndPlainTransferAndIsOneWhereNothingMoves) {
  const Scene s = two_pieces();
  for (const double c : {0.5, 2.0}) {
    std::vector<Eigen::MatrixXd> artist;
    for (const Eigen::MatrixXd& D : s.transferred) artist.push_back(c * D);
    const ks::AmplitudeModel m = ks::build_amplitude_model(s.V, s.F, ks::bounding_box_diagonal(s.V), s.transferred, artist);
    EXPECT_NEAR(m.global, c, 1e-12);
    // Every local scale and every neighbourhood prior is c, so each shrunk
    // estimate is a convex mix of c and 1.
    EXPECT_GE(m.alpha.minCoeff(), std::min(c, 1.0) - 1e-12) << c;
    EXPECT_LE(m.alpha.maxCoeff(), std::max(c, 1.0) + 1e-12) << c;
    // Where the examples move most, the scale is well on c's side of the
    // middle; on the piece no example moves (and no diffusion reaches) it is 1.
    Eigen::Index most = 0;
    s.transferred[0].topRows(s.first_piece).rowwise().squaredNorm().maxCoeff(&most);
    EXPECT_LT(std::abs(m.alpha(most) - c), 0.5 * std::abs(1.0 - c)) << c;
    EXPECT_LT((m.alpha.tail(s.V.rows() - s.first_piece).array() - 1.0).abs().maxCoeff(), 1e-12) << c;
  }
}

TEST(Amplitude, DependsOnNeitherTheFrameNorTheVertexOrder) {
  const Scene s = two_pieces();
  std::vector<Eigen::MatrixXd> artist;
  for (size_t m = 0; m < s.transferred.size(); ++m)
    artist.push_back((0.6 + 0.3 * static_cast<double>(m)) * s.transferred[m] +
                     0.02 * ks::testing::bump(s.V, 0.0, 0.3, 0.5, {0.0, 0.1, 0.0}));
  const ks::AmplitudeModel base = ks::build_amplitude_model(s.V, s.F, ks::bounding_box_diagonal(s.V), s.transferred, artist);

  // A similarity: turned, scaled by 7, moved; the diagonal given turns with it.
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const double k = 7.0;
  const auto move = [&](const Eigen::MatrixXd& X, bool points) {
    Eigen::MatrixXd Y = k * X * R.transpose();
    if (points) Y.rowwise() += Eigen::RowVector3d(1.0, -2.0, 0.5);
    return Y;
  };
  std::vector<Eigen::MatrixXd> tt, ta;
  for (size_t m = 0; m < artist.size(); ++m)
    tt.push_back(move(s.transferred[m], false)), ta.push_back(move(artist[m], false));
  const ks::AmplitudeModel turned = ks::build_amplitude_model(move(s.V, true), s.F, k * ks::bounding_box_diagonal(s.V), tt, ta);
  EXPECT_LT((turned.alpha - base.alpha).cwiseAbs().maxCoeff(), 1e-10);

  // The vertices in another order.
  std::vector<int> order(static_cast<size_t>(s.V.rows()));
  for (size_t v = 0; v < order.size(); ++v) order[v] = static_cast<int>(v);
  std::shuffle(order.begin(), order.end(), std::mt19937(5));
  std::vector<int> where(order.size());
  for (size_t v = 0; v < order.size(); ++v) where[static_cast<size_t>(order[v])] = static_cast<int>(v);
  const auto permute = [&](const Eigen::MatrixXd& X) {
    Eigen::MatrixXd Y(X.rows(), X.cols());
    for (Eigen::Index v = 0; v < X.rows(); ++v) Y.row(where[static_cast<size_t>(v)]) = X.row(v);
    return Y;
  };
  Eigen::MatrixXi F = s.F;
  for (Eigen::Index i = 0; i < F.size(); ++i) F(i) = where[static_cast<size_t>(F(i))];
  std::vector<Eigen::MatrixXd> pt, pa;
  for (size_t m = 0; m < artist.size(); ++m) pt.push_back(permute(s.transferred[m])), pa.push_back(permute(artist[m]));
  const ks::AmplitudeModel shuffled = ks::build_amplitude_model(permute(s.V), F, ks::bounding_box_diagonal(s.V), pt, pa);
  for (Eigen::Index v = 0; v < s.V.rows(); ++v)
    EXPECT_NEAR(shuffled.alpha(where[static_cast<size_t>(v)]), base.alpha(v), 1e-12) << v;
}

TEST(Amplitude, ScalesEachVertexsDisplacement) {
  ks::AmplitudeModel m;
  m.alpha = Eigen::Vector3d(0.5, 1.0, 2.0);
  Eigen::MatrixXd D(3, 3);
  D << 1, 2, 3, 4, 5, 6, 7, 8, 9;
  ks::apply_amplitude(m, D);
  Eigen::MatrixXd want(3, 3);
  want << 0.5, 1, 1.5, 4, 5, 6, 14, 16, 18;
  EXPECT_EQ(D, want);
}

TEST(Amplitude, ParsesItsChoices) {
  for (const ks::Correction c : {ks::Correction::amplitude, ks::Correction::mapping, ks::Correction::both})
    EXPECT_EQ(ks::parse_correction(ks::to_string(c)), c);
  EXPECT_THROW(ks::parse_correction("blend"), std::invalid_argument);
}
