// Mathematical identities of the per-triangle reference (docs/method.md §0, §4).
#include <gtest/gtest.h>

#include <numbers>
#include <random>

#include "compute/kernels.h"
#include "compute/math/triangle_math.h"

namespace ks = keysmith;
using ks::tri::Mat3;
using ks::tri::Quat;
using ks::tri::Vec3;

namespace {

// Double-precision identities on well-conditioned 3x3 input hold to a few
// hundred ulps; 1e-12 leaves room for the SVD's iterations.
constexpr double kTight = 1e-12;
// Through eigen-decompositions (log/exp) rounding grows with the condition
// number; matrices here have eigenvalues within [0.3, 3].
constexpr double kEigen = 1e-10;

Mat3 random_matrix(std::mt19937& rng, double spread = 1.0) {
  std::uniform_real_distribution<double> u(-spread, spread);
  Mat3 A;
  for (int i = 0; i < 9; ++i) A(i / 3, i % 3) = u(rng);
  return A;
}

// A random mapping with det > 0 and moderate condition number: a rotation times
// a symmetric positive definite stretch.
Mat3 random_mapping(std::mt19937& rng) {
  std::uniform_real_distribution<double> s(0.3, 3.0);
  const Mat3 Q1 = Quat::UnitRandom().toRotationMatrix();
  Eigen::JacobiSVD<Mat3> svd(random_matrix(rng), Eigen::ComputeFullU);
  Mat3 U = svd.matrixU();
  if (U.determinant() < 0) U.col(0) *= -1;
  const Vec3 d(s(rng), s(rng), s(rng));
  return Q1 * U * d.asDiagonal() * U.transpose();
}

// P random example mappings as the blend takes them: the quaternions of their
// rotations (w, x, y, z) and the logarithms of their stretches (sym_pack).
struct BlendExamples {
  std::vector<Mat3> f;
  Eigen::Matrix<double, Eigen::Dynamic, 4> quats;
  Eigen::Matrix<double, Eigen::Dynamic, 6> logs;
};
BlendExamples random_blend_examples(std::mt19937& rng, int P) {
  BlendExamples e{std::vector<Mat3>(static_cast<size_t>(P)), decltype(BlendExamples::quats)(P, 4),
                  decltype(BlendExamples::logs)(P, 6)};
  for (int m = 0; m < P; ++m) {
    e.f[static_cast<size_t>(m)] = random_mapping(rng);
    Mat3 R, Y;
    EXPECT_TRUE(ks::tri::polar_decomposition(e.f[static_cast<size_t>(m)], R, Y));
    const Quat q = ks::tri::rotation_quaternion(R);
    e.quats.row(m) << q.w(), q.x(), q.y(), q.z();
    e.logs.row(m) = ks::tri::sym_pack(ks::tri::sym_log(Y)).transpose();
  }
  return e;
}

Eigen::MatrixXd random_vertices(std::mt19937& rng, int n) {
  std::uniform_real_distribution<double> u(-1, 1);
  Eigen::MatrixXd V(n, 3);
  for (int i = 0; i < n; ++i) V.row(i) << u(rng), u(rng), u(rng);
  return V;
}

}  // namespace

TEST(TriangleMath, NeutralGradientIsIdentity) {
  std::mt19937 rng(1);
  const Eigen::MatrixXd V = random_vertices(rng, 30);
  Eigen::MatrixXi F(10, 3);
  for (int i = 0; i < 10; ++i) F.row(i) << 3 * i, 3 * i + 1, 3 * i + 2;
  const ks::RestFrames rest = ks::compute_rest_frames(V, F);
  auto J = ks::make_reference_backend()->deformation_gradients(rest, {V});
  for (int i = 0; i < 10; ++i) EXPECT_LT((ks::tri::unpack(J[0].row(i)) - Mat3::Identity()).norm(), kTight);
}

TEST(TriangleMath, GradientOfAffineMap) {
  std::mt19937 rng(2);
  const Eigen::MatrixXd V = random_vertices(rng, 60);
  Eigen::MatrixXi F(20, 3);
  for (int i = 0; i < 20; ++i) F.row(i) << 3 * i, 3 * i + 1, 3 * i + 2;
  const ks::RestFrames rest = ks::compute_rest_frames(V, F);
  auto backend = ks::make_reference_backend();
  for (int trial = 0; trial < 5; ++trial) {
    const Mat3 A = random_mapping(rng);
    const Vec3 t = Vec3::Random();
    const Eigen::MatrixXd X = ((A * V.transpose()).colwise() + t).transpose();
    const Eigen::MatrixXd J = backend->deformation_gradients(rest, {X})[0];
    // Sumner's normal edge of the deformed triangle is A n only for a
    // similarity, so a general affine map is recovered on the triangle's plane:
    // J e = A e for both edges, and the plane-only gradient operator gives A P.
    for (int i = 0; i < 20; ++i) {
      const Mat3 Ji = ks::tri::unpack(J.row(i));
      const Vec3 e1 = V.row(F(i, 1)) - V.row(F(i, 0)), e2 = V.row(F(i, 2)) - V.row(F(i, 0));
      EXPECT_LT((Ji * e1 - A * e1).norm(), kTight * (1 + e1.norm()));
      EXPECT_LT((Ji * e2 - A * e2).norm(), kTight * (1 + e2.norm()));
      Vec3 g[3];
      ks::tri::gradient_operator(ks::tri::unpack(rest.Vinv.row(i)), g[0], g[1], g[2]);
      Mat3 G = Mat3::Zero();
      for (int c = 0; c < 3; ++c) G += X.row(F(i, c)).transpose() * g[c].transpose();
      const Vec3 n = rest.normal.row(i).transpose();
      EXPECT_LT((G - A * (Mat3::Identity() - n * n.transpose())).norm(), 1e-10);
    }
    // A similarity (rotation and uniform scale) is recovered in full.
    const Mat3 Sim = 1.7 * Quat::UnitRandom().toRotationMatrix();
    const Eigen::MatrixXd Y = ((Sim * V.transpose()).colwise() + t).transpose();
    const Eigen::MatrixXd JS = backend->deformation_gradients(rest, {Y})[0];
    for (int i = 0; i < 20; ++i) EXPECT_LT((ks::tri::unpack(JS.row(i)) - Sim).norm(), kTight * 10);
  }
}

TEST(TriangleMath, DegenerateRestTriangleIsReportedNotNaN) {
  Eigen::MatrixXd V(4, 3);
  V << 0, 0, 0, 1, 0, 0, 2, 0, 0, 0, 1, 0;  // first triangle is a line
  Eigen::MatrixXi F(2, 3);
  F << 0, 1, 2, 0, 1, 3;
  const ks::RestFrames rest = ks::compute_rest_frames(V, F);
  EXPECT_EQ(rest.degenerate_count, 1);
  EXPECT_EQ(rest.valid[0], 0);
  EXPECT_EQ(rest.valid[1], 1);
  EXPECT_TRUE(rest.Vinv.allFinite());
  // A deformed triangle collapsed to a point still has a finite gradient.
  Eigen::MatrixXd X = V;
  X.row(3) = X.row(0);
  X.row(1) = X.row(0);
  EXPECT_TRUE(ks::make_reference_backend()->deformation_gradients(rest, {X})[0].allFinite());
}

TEST(TriangleMath, PolarDecomposition) {
  std::mt19937 rng(3);
  int decomposed = 0;
  for (int trial = 0; trial < 500; ++trial) {
    const Mat3 A = random_matrix(rng);
    Mat3 R, Y;
    const bool ok = ks::tri::polar_decomposition(A, R, Y);
    ASSERT_EQ(ok, A.determinant() > 0);
    if (!ok) continue;
    ++decomposed;
    EXPECT_LT((R.transpose() * R - Mat3::Identity()).norm(), kTight);
    EXPECT_NEAR(R.determinant(), 1.0, kTight);
    EXPECT_LT((Y - Y.transpose()).norm(), kTight);
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<Mat3>(Y).eigenvalues().minCoeff(), 0.0);
    EXPECT_LT((R * Y - A).norm(), kTight * (1 + A.norm()));
  }
  EXPECT_GT(decomposed, 150);  // about half of random matrices have det > 0
}

TEST(TriangleMath, SymmetricLogExpRoundTrip) {
  std::mt19937 rng(4);
  for (int trial = 0; trial < 200; ++trial) {
    Mat3 R, Y;
    ASSERT_TRUE(ks::tri::polar_decomposition(random_mapping(rng), R, Y));
    EXPECT_LT((ks::tri::sym_exp(ks::tri::sym_log(Y)) - Y).norm(), kEigen);
    const Mat3 L = ks::tri::sym_log(Y);
    EXPECT_LT((L - L.transpose()).norm(), kTight);
  }
}

TEST(TriangleMath, QuaternionLogAndExpAreInversesAndScaledLogsAreSlerp) {
  std::mt19937 rng(5);
  for (int trial = 0; trial < 200; ++trial) {
    const Quat q = ks::tri::rotation_quaternion(Quat::UnitRandom().toRotationMatrix());
    EXPECT_GE(q.w(), 0.0);
    const ks::tri::Vec3 v = ks::tri::half_rotation_vector(q);
    EXPECT_LE(v.norm(), 0.5 * std::numbers::pi + kTight);  // the short arc
    EXPECT_LT(ks::tri::quaternion_exp(v).angularDistance(q), 1e-9);
    EXPECT_LT(ks::tri::quaternion_exp(0.0 * v).angularDistance(Quat::Identity()), kTight);
    // exp(w log q) = slerp(1, q, w).
    for (const double w : {0.25, 0.5, 0.8})
      EXPECT_LT(ks::tri::quaternion_exp(w * v).angularDistance(Quat::Identity().slerp(w, q)), 1e-9);
  }
  // Near the identity the logarithm keeps its relative accuracy.
  const Quat tiny(std::sqrt(1.0 - 1e-18), 1e-9, 0.0, 0.0);
  EXPECT_NEAR(ks::tri::half_rotation_vector(tiny).x() / 1e-9, 1.0, 1e-12);
  EXPECT_EQ(ks::tri::half_rotation_vector(Quat::Identity()).norm(), 0.0);
}

TEST(TriangleMath, BlendOneHotReturnsThatMapping) {
  std::mt19937 rng(6);
  const int P = 4;
  const BlendExamples e = random_blend_examples(rng, P);
  const auto& quats = e.quats;
  const auto& logs = e.logs;
  const std::vector<Mat3>& f = e.f;
  for (int m = 0; m < P; ++m) {
    Eigen::VectorXd w = Eigen::VectorXd::Zero(P);
    w(m) = 1;
    EXPECT_LT((ks::tri::blend_mapping(quats, logs, w) - f[m]).norm(), kEigen * (1 + f[m].norm()));
  }
  // Zero weights give the identity.
  EXPECT_LT((ks::tri::blend_mapping(quats, logs, Eigen::VectorXd::Zero(P)) - Mat3::Identity()).norm(), kTight);
}

// The blend is a weighted sum of logarithms: any order of the examples gives
// the same mapping (a product of quaternion powers would not), and where the
// rotations share an axis it is their product of powers.
TEST(TriangleMath, BlendDoesNotDependOnTheOrderOfTheExamples) {
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int P = 5;
  for (int trial = 0; trial < 100; ++trial) {
    const BlendExamples e = random_blend_examples(rng, P);
    Eigen::VectorXd w(P);
    for (int m = 0; m < P; ++m) w(m) = u(rng);
    const std::vector<int> order = {3, 0, 4, 2, 1};
    BlendExamples reordered = e;
    Eigen::VectorXd w2(P);
    for (int m = 0; m < P; ++m) {
      reordered.quats.row(m) = e.quats.row(order[m]);
      reordered.logs.row(m) = e.logs.row(order[m]);
      w2(m) = w(order[m]);
    }
    const Mat3 a = ks::tri::blend_mapping(e.quats, e.logs, w);
    const Mat3 b = ks::tri::blend_mapping(reordered.quats, reordered.logs, w2);
    EXPECT_LT((a - b).norm(), 1e-12 * (1 + a.norm()));
  }
  const ks::tri::Vec3 axis = ks::tri::Vec3(1, 2, -1).normalized();
  const Quat q1(Eigen::AngleAxisd(0.7, axis)), q2(Eigen::AngleAxisd(-0.3, axis));
  Eigen::Matrix<double, 2, 4> quats;
  quats << q1.w(), q1.x(), q1.y(), q1.z(), q2.w(), q2.x(), q2.y(), q2.z();
  const Eigen::Matrix<double, 2, 6> logs = Eigen::Matrix<double, 2, 6>::Zero();
  const Eigen::Vector2d w(0.5, 0.25);
  const Mat3 product = Eigen::AngleAxisd(0.5 * 0.7 - 0.25 * 0.3, axis).toRotationMatrix();
  EXPECT_LT((ks::tri::blend_mapping(quats, logs, w) - product).norm(), 1e-12);
}

TEST(TriangleMath, BlendNeverFlips) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.5, 1.5);  // weights past [0, 1] too
  const int P = 5;
  for (int trial = 0; trial < 300; ++trial) {
    const BlendExamples e = random_blend_examples(rng, P);
    const auto& quats = e.quats;
    const auto& logs = e.logs;
    Eigen::VectorXd w(P);
    for (int m = 0; m < P; ++m) w(m) = u(rng);
    EXPECT_GT(ks::tri::blend_mapping(quats, logs, w).determinant(), 0.0);
  }
}
