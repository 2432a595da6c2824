// Closest compatible points (host/core/closest_point.h) on a unit square in
// z = 0 split along its diagonal, where every answer is known by hand.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "host/core/closest_point.h"

namespace ks = keysmith;

namespace {

// The closest point is computed in double on the mesh's own positions (the
// BVH's float copy only prunes), so hand answers hold to a few roundings.
constexpr double kTol = 1e-12;

const double kMinCos30 = std::cos(30.0 * std::numbers::pi / 180.0);  // normals within 30 degrees

// Corners 0..3 counter-clockwise from the origin; triangles (0, 1, 2) and
// (0, 2, 3) share the diagonal (0, 2); the four sides are open edges.
struct Square {
  Eigen::MatrixXd V{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  Eigen::MatrixXi F{{0, 1, 2}, {0, 2, 3}};
};

const Eigen::Vector3d kUp(0, 0, 1);

}  // namespace

TEST(ClosestPoint, PointAboveTheInteriorProjectsToItsFoot) {
  const Square s;
  const ks::ClosestPointIndex index(s.V, s.F);
  const Eigen::Vector3d p(0.75, 0.25, 0.5);  // above triangle 0's interior
  const ks::ClosestHit hit = index.closest(p, kUp, 1.0, kMinCos30);
  ASSERT_TRUE(hit.found());
  EXPECT_EQ(hit.triangle, 0);
  EXPECT_NEAR((hit.point - Eigen::Vector3d(0.75, 0.25, 0)).norm(), 0, kTol);
  EXPECT_NEAR(hit.distance, 0.5, kTol);
  EXPECT_NEAR(hit.barycentric.sum(), 1.0, kTol);
  EXPECT_GT(hit.barycentric.minCoeff(), 0);
  // The weights reproduce the point from the triangle's corners.
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  for (int c = 0; c < 3; ++c) x += hit.barycentric(c) * s.V.row(s.F(0, c)).transpose();
  EXPECT_NEAR((x - hit.point).norm(), 0, kTol);
  EXPECT_FALSE(hit.on_boundary);
}

TEST(ClosestPoint, NormalBeyondTheAngleFindsNothing) {
  const Square s;
  const ks::ClosestPointIndex index(s.V, s.F);
  const Eigen::Vector3d p(0.75, 0.25, 0.5);
  // 45 degrees from the square's normal: outside a 30 degree cone, inside a 60 degree one.
  const Eigen::Vector3d tilted = Eigen::Vector3d(1, 0, 1).normalized();
  EXPECT_FALSE(index.closest(p, tilted, 1.0, kMinCos30).found());
  EXPECT_TRUE(index.closest(p, tilted, 1.0, std::cos(60.0 * std::numbers::pi / 180.0)).found());
  EXPECT_FALSE(index.closest(p, -kUp, 1.0, kMinCos30).found());                    // facing away
  EXPECT_TRUE(index.closest(p, Eigen::Vector3d::Zero(), 1.0, kMinCos30).found());  // zero: any normal
}

TEST(ClosestPoint, PointOutsideTheRadiusFindsNothing) {
  const Square s;
  const ks::ClosestPointIndex index(s.V, s.F);
  const Eigen::Vector3d p(0.75, 0.25, 0.5);  // 0.5 from the square
  EXPECT_FALSE(index.closest(p, kUp, 0.49, kMinCos30).found());
  EXPECT_TRUE(index.closest(p, kUp, 0.51, kMinCos30).found());
}

TEST(ClosestPoint, OnBoundaryAtAnOpenEdgeOnly) {
  const Square s;
  const ks::ClosestPointIndex index(s.V, s.F);
  // Beside the open side y = 0: the closest point is on it, (0.5, 0, 0).
  const ks::ClosestHit side = index.closest({0.5, -0.3, 0.1}, Eigen::Vector3d::Zero(), 1.0, kMinCos30);
  ASSERT_TRUE(side.found());
  EXPECT_NEAR((side.point - Eigen::Vector3d(0.5, 0, 0)).norm(), 0, kTol);
  EXPECT_TRUE(side.on_boundary);
  // Above the shared diagonal: on an edge, but not an open one.
  const ks::ClosestHit diagonal = index.closest({0.3, 0.3, 0.2}, kUp, 1.0, kMinCos30);
  ASSERT_TRUE(diagonal.found());
  EXPECT_NEAR((diagonal.point - Eigen::Vector3d(0.3, 0.3, 0)).norm(), 0, kTol);
  EXPECT_FALSE(diagonal.on_boundary);
  // With triangle 1 alone indexed, the diagonal is the subset's open edge.
  const ks::ClosestPointIndex half(s.V, s.F, {1});
  const ks::ClosestHit cut = half.closest({0.75, 0.25, 0.5}, kUp, 1.0, kMinCos30);
  ASSERT_TRUE(cut.found());
  EXPECT_EQ(cut.triangle, 1);
  EXPECT_NEAR((cut.point - Eigen::Vector3d(0.5, 0.5, 0)).norm(), 0, kTol);
  EXPECT_TRUE(cut.on_boundary);
}

TEST(ClosestPoint, RowsAgreeWithSingleQueries) {
  const Square s;
  const ks::ClosestPointIndex index(s.V, s.F);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.5, 1.5);
  Eigen::MatrixXd P(200, 3), N(200, 3);
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    P.row(i) << u(rng), u(rng), u(rng);
    N.row(i) = kUp.transpose();
  }
  const auto hits = index.closest_rows(P, N, 0.8, kMinCos30);
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const ks::ClosestHit one = index.closest(P.row(i).transpose(), kUp, 0.8, kMinCos30);
    const ks::ClosestHit& row = hits[static_cast<size_t>(i)];
    ASSERT_EQ(row.found(), one.found()) << i;
    if (!one.found()) continue;
    EXPECT_EQ(row.point, one.point) << i;
    EXPECT_EQ(row.on_boundary, one.on_boundary) << i;
  }
}

TEST(ClosestPoint, ClosestOnTriangleIsNoFartherThanAnyPointOfIt) {
  // Seeded random points and triangles: weights are non-negative, sum to 1,
  // and no point of the triangle (on a barycentric grid) is closer.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  const auto random_point = [&] { return Eigen::Vector3d(u(rng), u(rng), u(rng)); };
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector3d a = random_point(), b = random_point(), c = random_point(), p = 2 * random_point();
    const Eigen::Vector3d w = ks::closest_on_triangle(p, a, b, c);
    EXPECT_GE(w.minCoeff(), -kTol) << trial;
    EXPECT_NEAR(w.sum(), 1.0, kTol) << trial;
    const double d = (w(0) * a + w(1) * b + w(2) * c - p).norm();
    constexpr int n = 20;
    for (int i = 0; i <= n; ++i)
      for (int j = 0; i + j <= n; ++j) {
        const double s = static_cast<double>(i) / n, t = static_cast<double>(j) / n;
        EXPECT_LE(d, ((1 - s - t) * a + s * b + t * c - p).norm() + kTol) << trial;
      }
  }
}

TEST(ClosestPoint, TriangleNormalsAreUnit) {
  const Square s;
  const ks::ClosestPointIndex index(s.V, s.F);
  const Eigen::MatrixXd& n = index.triangle_normals();
  ASSERT_EQ(n.rows(), 2);
  for (Eigen::Index t = 0; t < 2; ++t) EXPECT_NEAR((n.row(t) - kUp.transpose()).norm(), 0, kTol);
}

// A point at the same distance from two triangles (here on the edge they
// share) goes to the lower triangle index, wherever the mesh stands: the
// choice must not follow the rounding of its coordinates.
TEST(ClosestPoint, TiesGoToTheLowerTriangleIndexWhereverTheMeshStands) {
  Eigen::MatrixXd V(4, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0;
  Eigen::MatrixXi F(2, 3);
  F << 0, 1, 2, 1, 3, 2;
  for (const double offset : {0.0, 0.3, 1.7, 1234.5}) {
    const Eigen::RowVector3d t(offset, -2.0 * offset, 0.5 * offset);
    const Eigen::MatrixXd moved = V.rowwise() + t;
    const ks::ClosestPointIndex index(moved, F);
    for (const double s : {0.1, 0.37, 0.5, 0.81}) {
      const Eigen::Vector3d p = (Eigen::RowVector3d(1.0 - s, s, 0.25) + t).transpose();
      const ks::ClosestHit hit = index.closest(p, Eigen::Vector3d::Zero(), 10.0, -2.0);
      EXPECT_EQ(hit.triangle, 0) << "offset " << offset << ", s " << s;
      EXPECT_NEAR(hit.distance, 0.25, 1e-9);
    }
  }
}
