// Pose-space weights (docs/method.md, "Pose-space weights"): the kernel
// regression's weights against their closed form, and the limits that make
// them safe to mix with the region weights.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "host/method/pose_space_weights.h"

namespace ks = keysmith;

namespace {

// Two triangles sharing an edge, in the z = 0 plane.
struct Patch {
  Eigen::MatrixXd V0;
  ks::RestFrames rest;
};

Patch patch() {
  Patch p;
  p.V0.resize(4, 3);
  p.V0 << 0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0;
  Eigen::MatrixXi F(2, 3);
  F << 0, 1, 2, 1, 3, 2;
  p.rest = ks::compute_rest_frames(p.V0, F);
  return p;
}

// The rest positions under the linear map A (every triangle's gradient
// restricted to the plane is A's).
Eigen::MatrixXd deformed(const Patch& p, const Eigen::Matrix3d& A) { return p.V0 * A.transpose(); }

// |J - S|^2 over the triangle's gradient as the stage forms it (Sumner's frame
// with the normal scaled by the square root of the deformed area).
double squared_distance(const Patch& p, const Eigen::MatrixXd& X, const Eigen::MatrixXd& Y, int i) {
  const ks::PoseSpaceModel a = ks::build_pose_space_model(p.rest, {X}), b = ks::build_pose_space_model(p.rest, {Y});
  return (a.gradients.row(i) - b.gradients.row(i)).squaredNorm();
}

}  // namespace

TEST(PoseSpaceWeights, MatchTheKernelRegressionsClosedForm) {
  const Patch p = patch();
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 0.15);
  std::vector<Eigen::MatrixXd> examples;
  for (int m = 0; m < 3; ++m) {
    Eigen::Matrix3d A = Eigen::Matrix3d::Identity();
    for (int k = 0; k < 9; ++k) A(k / 3, k % 3) += n(rng);
    examples.push_back(deformed(p, A));
  }
  const ks::PoseSpaceModel model = ks::build_pose_space_model(p.rest, examples);
  Eigen::Matrix3d A = Eigen::Matrix3d::Identity();
  for (int k = 0; k < 9; ++k) A(k / 3, k % 3) += n(rng);
  const Eigen::MatrixXd X = deformed(p, A);
  const Eigen::MatrixXd W = ks::pose_space_weights(model, p.rest, X);
  ASSERT_EQ(W.rows(), 2);
  ASSERT_EQ(W.cols(), 3);
  const double h2 = ks::kPoseSpaceWidth * ks::kPoseSpaceWidth;
  for (int i = 0; i < 2; ++i) {
    double sum = std::exp(-squared_distance(p, X, p.V0, i) / h2);
    Eigen::Vector3d k;
    for (int m = 0; m < 3; ++m) sum += (k(m) = std::exp(-squared_distance(p, X, examples[m], i) / h2));
    for (int m = 0; m < 3; ++m) EXPECT_NEAR(W(i, m), k(m) / sum, 1e-12) << i << " " << m;
    EXPECT_LT(W.row(i).sum(), 1.0);  // the neutral keeps its share
    EXPECT_GT(W.row(i).minCoeff(), 0.0);
  }
}

TEST(PoseSpaceWeights, AStillTriangleLeansOnTheNeutralAndAnExamplesOwnMotionOnIt) {
  const Patch p = patch();
  Eigen::Matrix3d big = Eigen::Matrix3d::Identity(), other = Eigen::Matrix3d::Identity();
  big(0, 0) = 3.0;  // a stretch and a shear, each over 4 kernel widths from the identity
  other(1, 0) = -3.0;
  const ks::PoseSpaceModel model = ks::build_pose_space_model(p.rest, {deformed(p, big), deformed(p, other)});
  // At rest: every example is far, the neutral near, so the weights vanish.
  const Eigen::MatrixXd still = ks::pose_space_weights(model, p.rest, p.V0);
  EXPECT_LT(still.maxCoeff(), 1e-6);
  // Deformed exactly like the first example: it takes (nearly) all the weight.
  const Eigen::MatrixXd like = ks::pose_space_weights(model, p.rest, deformed(p, big));
  EXPECT_GT(like.col(0).minCoeff(), 1.0 - 1e-6);
  EXPECT_LT(like.col(1).maxCoeff(), 1e-6);
}

TEST(PoseSpaceWeights, StayFiniteFarFromEveryExampleAndZeroOnDegenerateTriangles) {
  Patch p = patch();
  const ks::PoseSpaceModel model = ks::build_pose_space_model(p.rest, {p.V0 * 1.1});
  // 1000 times the size: every exponential underflows unless taken relative
  // to the nearest.
  const Eigen::MatrixXd far = ks::pose_space_weights(model, p.rest, p.V0 * 1000.0);
  EXPECT_TRUE(far.allFinite());
  EXPECT_NEAR(far(0, 0), 1.0, 1e-9);  // the example is the nearer of the two
  // A degenerate rest triangle has no gradient: no weights.
  Eigen::MatrixXd flat = p.V0;
  flat.row(3) = flat.row(1);  // triangle 1 collapses to an edge
  const ks::RestFrames rest = ks::compute_rest_frames(flat, p.rest.F);
  ASSERT_FALSE(rest.valid[1]);
  const ks::PoseSpaceModel m2 = ks::build_pose_space_model(rest, {flat * 1.1});
  const Eigen::MatrixXd W = ks::pose_space_weights(m2, rest, flat * 1.2);
  EXPECT_EQ(W(1, 0), 0.0);
  EXPECT_GT(W(0, 0), 0.0);
}

TEST(PoseSpaceWeights, ATriangleNoExampleDeformsKeepsItsRegionWeights) {
  // Vertex 0 belongs to triangle 0 alone: moving it deforms triangle 0 and
  // leaves triangle 1 (1, 3, 2) as it is.
  const Patch p = patch();
  Eigen::MatrixXd example = p.V0;
  example(0, 0) = -0.8;
  const ks::PoseSpaceModel model = ks::build_pose_space_model(p.rest, {example});
  EXPECT_GT(model.evidence(0), 0.99);
  EXPECT_EQ(model.evidence(1), 0.0);
  Eigen::MatrixXd region(2, 1), pose(2, 1);
  region << 0.2, 0.7;
  pose << 0.9, 0.1;
  Eigen::MatrixXd w = region;
  ks::mix_pose_space_weights(w, pose, model, 0.5);
  EXPECT_NEAR(w(0, 0), 0.5 * 0.2 + 0.5 * 0.9, 1e-3);
  EXPECT_EQ(w(1, 0), 0.7);  // no evidence: the region weight as it was
  w = region;
  ks::mix_pose_space_weights(w, pose, model, 0.0);
  EXPECT_EQ(w, region);  // share 0: the paper's region weights exactly
}
