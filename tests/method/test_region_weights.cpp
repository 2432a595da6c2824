// The bounded weight solve of docs/method.md §3: KKT optimality and agreement with
// brute force over every active set.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <random>

#include "host/method/region_weights.h"

namespace ks = keysmith;

namespace {

double objective(const Eigen::MatrixXd& G, const Eigen::VectorXd& b, const Eigen::VectorXd& w) {
  return 0.5 * w.dot(G * w) - b.dot(w);
}

// Exhaustive minimum over the 3^P assignments of each variable to lo, hi or
// free: the reference for small P.
double brute_force_minimum(const Eigen::MatrixXd& G, const Eigen::VectorXd& b) {
  const int P = static_cast<int>(b.size());
  int combos = 1;
  for (int i = 0; i < P; ++i) combos *= 3;
  double best = 0.0;  // w = 0 is feasible
  for (int c = 0; c < combos; ++c) {
    Eigen::VectorXd w = Eigen::VectorXd::Zero(P);
    std::vector<int> free_vars;
    int code = c;
    for (int i = 0; i < P; ++i, code /= 3) {
      if (code % 3 == 1) w(i) = 1.0;
      if (code % 3 == 2) free_vars.push_back(i);
    }
    if (!free_vars.empty()) {
      const int nf = static_cast<int>(free_vars.size());
      Eigen::MatrixXd GFF(nf, nf);
      Eigen::VectorXd rhs(nf);
      for (int a = 0; a < nf; ++a) {
        rhs(a) = b(free_vars[a]) - G.row(free_vars[a]).dot(w);
        for (int d = 0; d < nf; ++d) GFF(a, d) = G(free_vars[a], free_vars[d]);
      }
      const Eigen::VectorXd x = GFF.ldlt().solve(rhs);
      bool feasible = true;
      for (int a = 0; a < nf; ++a) feasible = feasible && x(a) >= 0 && x(a) <= 1, w(free_vars[a]) = x(a);
      if (!feasible) continue;
    }
    best = std::min(best, objective(G, b, w));
  }
  return best;
}

}  // namespace

TEST(RegionWeights, BoundedMatchesBruteForceAndKkt) {
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0, 1);
  for (int trial = 0; trial < 300; ++trial) {
    const int P = 1 + trial % 5;
    Eigen::MatrixXd B(20, P);
    for (int i = 0; i < B.size(); ++i) B.data()[i] = n(rng);
    Eigen::VectorXd v(20);
    for (int i = 0; i < 20; ++i) v(i) = 1.5 * n(rng);
    const Eigen::MatrixXd G = B.transpose() * B;
    const Eigen::VectorXd b = B.transpose() * v;
    const Eigen::VectorXd w = ks::solve_box_qp(G, b);
    ASSERT_EQ(w.size(), P);
    EXPECT_GE(w.minCoeff(), 0.0);
    EXPECT_LE(w.maxCoeff(), 1.0);
    EXPECT_NEAR(objective(G, b, w), brute_force_minimum(G, b), 1e-9 * (1 + std::abs(objective(G, b, w))));
    const Eigen::VectorXd grad = G * w - b;
    for (int i = 0; i < P; ++i) {
      if (w(i) > 1e-12 && w(i) < 1 - 1e-12) EXPECT_NEAR(grad(i), 0.0, 1e-8);
      if (w(i) <= 1e-12) EXPECT_GE(grad(i), -1e-8);
      if (w(i) >= 1 - 1e-12) EXPECT_LE(grad(i), 1e-8);
    }
  }
}

TEST(RegionWeights, ExactBlendIsRecovered) {
  std::mt19937 rng(12);
  std::normal_distribution<double> n(0, 1);
  Eigen::MatrixXd B(30, 4);
  for (int i = 0; i < B.size(); ++i) B.data()[i] = n(rng);
  const Eigen::Vector4d truth(0.2, 0.0, 0.7, 1.0);
  const Eigen::VectorXd v = B * truth;
  for (auto solve : {ks::WeightSolve::bounded, ks::WeightSolve::clamped}) {
    const Eigen::VectorXd w = ks::region_weights(B.transpose() * B, B.transpose() * v, solve);
    EXPECT_LT((w - truth).norm(), 1e-9);
    EXPECT_NEAR(ks::fit_residual(B.transpose() * B, B.transpose() * v, v.squaredNorm(), w), 0.0, 1e-12);
  }
}

TEST(RegionWeights, ExampleThatDoesNotMoveTheRegionGetsZeroWeight) {
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(10, 2);
  B.col(0).setLinSpaced(10, 0.1, 1.0);  // column 1 is all zero: a rank-deficient Gram matrix
  const Eigen::VectorXd v = 0.5 * B.col(0);
  const Eigen::VectorXd w = ks::solve_box_qp(B.transpose() * B, B.transpose() * v);
  EXPECT_NEAR(w(0), 0.5, 1e-9);
  EXPECT_NEAR(w(1), 0.0, 1e-12);
}

TEST(RegionWeights, FarFromExamplesHasResidualNearOne) {
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(6, 1);
  B(0, 0) = 1;
  Eigen::VectorXd v = Eigen::VectorXd::Zero(6);
  v(3) = 2;  // orthogonal to the only example
  const Eigen::MatrixXd G = B.transpose() * B;
  const Eigen::VectorXd b = B.transpose() * v;
  EXPECT_NEAR(ks::fit_residual(G, b, v.squaredNorm(), ks::solve_box_qp(G, b)), 1.0, 1e-12);
}

// Two examples that move a region nearly opposite ways (mouthLeft and its
// mirror image in a mid-face region) and share a small common motion d. A
// shape that makes only d is fitted by adding both at half weight, where
// their displacements cancel; uncoupled, the fit uses each for what it shares
// with the shape alone, and an exact match of one example keeps weight 1.
TEST(RegionWeights, UncoupledOpposedExamplesDoNotCancel) {
  std::mt19937 rng(13);
  std::normal_distribution<double> n(0, 1);
  Eigen::VectorXd side(40), d(40);
  for (int i = 0; i < 40; ++i) side(i) = n(rng), d(i) = n(rng);
  d *= 0.1 * side.norm() / d.norm();
  Eigen::MatrixXd B(40, 2);
  B.col(0) = side + d;   // the example
  B.col(1) = -side + d;  // its mirror image
  const Eigen::MatrixXd G = B.transpose() * B;
  ASSERT_LT(G(0, 1), 0.0);
  const Eigen::MatrixXd U = ks::uncouple_opposed(G);
  EXPECT_EQ(U(0, 1), 0.0);
  EXPECT_EQ(U(1, 0), 0.0);
  EXPECT_EQ(U.diagonal(), G.diagonal());

  const Eigen::VectorXd coupled = ks::solve_box_qp(G, B.transpose() * d);
  const Eigen::VectorXd uncoupled = ks::solve_box_qp(U, B.transpose() * d);
  // Coupled: half of each, which is d exactly, and half of each correction.
  EXPECT_NEAR(coupled(0), 0.5, 1e-9);
  EXPECT_NEAR(coupled(1), 0.5, 1e-9);
  // Uncoupled: each weight is the example's share of d, about 0.01.
  EXPECT_LT(uncoupled.maxCoeff(), 0.05);
  for (int m = 0; m < 2; ++m) {
    const Eigen::VectorXd w = ks::solve_box_qp(U, G.col(m));
    EXPECT_NEAR(w(m), 1.0, 1e-9);  // the solve's own tiny ridge
    EXPECT_NEAR(w(1 - m), 0.0, 1e-12);
  }
}

// Uncoupling can leave a matrix that is not positive semi-definite (three
// examples, two opposed and a third their difference); the diagonal is then
// raised until it is.
TEST(RegionWeights, UncoupledGramStaysPositiveSemiDefinite) {
  std::mt19937 rng(14);
  std::normal_distribution<double> n(0, 1);
  for (int trial = 0; trial < 200; ++trial) {
    const int P = 2 + trial % 6;
    Eigen::MatrixXd B(12, P);
    for (int i = 0; i < B.size(); ++i) B.data()[i] = n(rng);
    if (P >= 3) B.col(2) = B.col(0) - B.col(1);
    const Eigen::MatrixXd U = ks::uncouple_opposed(B.transpose() * B);
    EXPECT_GE(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(U).eigenvalues()(0), -1e-9 * U.diagonal().maxCoeff());
    for (Eigen::Index i = 0; i < P; ++i)
      for (Eigen::Index j = 0; j < P; ++j)
        if (i != j) EXPECT_GE(U(i, j), 0.0);
  }
}
