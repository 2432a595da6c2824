// The fast CPU backend (compute/cpu/cpu_backend.cpp) against the double
// reference: its float32 chains against the reference's composed chains on
// seeded random input and on the bundled ICT face, its set-up decomposition,
// the whole retarget within the project's bar, and results that depend on
// neither the batch size nor the thread count.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>

#include "compute/chains.h"
#include "compute/cpu/simd.h"
#include "compute/kernels.h"
#include "compute/math/parallel_for.h"
#include "compute/math/triangle_math.h"
#include "host/io/blendshape_io.h"
#include "host/method/pipeline.h"
#include "host/method/target_model.h"
#include "tests/support/synthetic_face.h"

namespace ks = keysmith;

namespace {

// Tolerances. The chains run in float (unit round-off 6e-8) on displacements
// and gradient *changes*, so their error is relative to the size of the
// change, not to the identity; the right-hand side at a vertex sums about six
// corner terms with cancellation, so the error is measured relative to the
// largest corner term at that vertex's triangles (the sum of magnitudes, as
// for the Vulkan kernels), floored at 1e-6 of the shape's largest. Each bound is about 10x the largest error measured
// (recorded as test properties).
//
// Transfer: dQ = [de1 de2 dn] V^-1 from float edges, then six float sums;
// measured 5.5e-6.
constexpr double kTransferTol = 2e-5;
// Retarget: the triangle weights (a sum of #regions products), P quaternion
// powers, expm1 by Taylor and squaring, R - I, then the corner terms; measured
// 3.1e-6.
constexpr double kRetargetTol = 2e-5;
// Vertex weights: means of sums of #regions float products of weights in
// [0, 1]; absolute. Measured 1.5e-7.
constexpr double kVertexWeightTol = 1e-6;
// The set-up decomposition is in double on both sides (Newton polar and
// Jacobi against SVD and Eigen's eigen-solver); measured 4e-15.
constexpr double kDecompositionTol = 1e-12;
// The project's bar for any backend against the reference: results within
// 1e-5 of the target's bounding-box diagonal (README, "The GPU path").
constexpr double kJobTol = 1e-5;

Eigen::MatrixXd identity_minus(const Eigen::MatrixXd& F, const std::vector<uint8_t>& valid) {
  Eigen::MatrixXd out = F;
  for (Eigen::Index i = 0; i < F.rows(); ++i)
    if (valid[static_cast<size_t>(i)]) out(i, 0) -= 1, out(i, 4) -= 1, out(i, 8) -= 1;
  return out;
}

// Per vertex, the largest corner term (F_p - I) g_c of the rows touching it:
// the scale of the float error of the right-hand side there.
Eigen::VectorXd corner_scale(const ks::RestFrames& target, const ks::TrianglePairs& rows, const Eigen::MatrixXd& dF) {
  const Eigen::Index n = static_cast<Eigen::Index>(rows.vertex_rows_offset.size()) - 1;
  Eigen::VectorXd scale = Eigen::VectorXd::Zero(n);
  for (Eigen::Index v = 0; v < n; ++v)
    for (int e = rows.vertex_rows_offset[v]; e < rows.vertex_rows_offset[v + 1]; ++e) {
      const int p = rows.vertex_rows_row[static_cast<size_t>(e)];
      ks::tri::Vec3 g[3];
      ks::tri::gradient_operator(ks::tri::unpack(target.Vinv.row(rows.target[p])), g[0], g[1], g[2]);
      const ks::tri::Vec3 term =
          ks::tri::unpack(dF.row(rows.source[p])) * g[rows.vertex_rows_corner[static_cast<size_t>(e)]];
      scale(v) = std::max(scale(v), term.cwiseAbs().maxCoeff());
    }
  return scale;
}

// The largest error of a vertex's right-hand side relative to its scale,
// where a scale below kScaleFloor of the shape's largest is taken as that:
// in the tail of a bump a vertex's corner terms are 1e-10 of the shape's,
// and an absolute error of 1e-14 there (measured) is nothing a result can
// show, though it is 1e-4 of so small a term.
constexpr double kScaleFloor = 1e-6;
double scaled_error(const Eigen::MatrixXd& got, const Eigen::MatrixXd& want, const Eigen::VectorXd& scale) {
  const double floor = std::max(kScaleFloor * scale.maxCoeff(), 1e-300);
  double worst = 0;
  for (Eigen::Index v = 0; v < want.rows(); ++v) {
    const double e = (got.row(v) - want.row(v)).cwiseAbs().maxCoeff();
    worst = std::max(worst, e / std::max(scale(v), floor));
  }
  return worst;
}

// A dome grid, its displacement fields of smooth bumps (seeded).
struct Scene {
  ks::Mesh mesh;
  ks::RestFrames rest;
  ks::TrianglePairs rows;
  std::vector<Eigen::MatrixXd> D;
};

Scene scene(int n, int shapes, unsigned seed) {
  Scene s;
  s.mesh = ks::testing::dome_grid(n);
  s.rest = ks::compute_rest_frames(s.mesh.V, s.mesh.F);
  s.rows = ks::identity_pairs(s.rest, static_cast<int>(s.mesh.V.rows()));
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int k = 0; k < shapes; ++k) {
    Eigen::MatrixXd D = Eigen::MatrixXd::Zero(s.mesh.V.rows(), 3);
    for (int b = 0; b < 4; ++b) {
      // Drawn in a stated order: the order of a call's arguments is the
      // compiler's, and the scene must not depend on it.
      const double cx = u(rng), cy = u(rng), radius = 0.2 + 0.3 * std::abs(u(rng));
      const double dx = 0.1 * u(rng), dy = 0.1 * u(rng), dz = 0.1 * u(rng);
      D += ks::testing::bump(s.mesh.V, cx, cy, radius, {dx, dy, dz});
    }
    s.D.push_back(D);
  }
  return s;
}

// Training mappings near the identity, as a character's corrections are:
// T = gradients of a styled copy of each shape.
ks::MappingDecomposition mappings(const Scene& s, int P, unsigned seed) {
  auto ref = ks::make_reference_backend();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<Eigen::MatrixXd> X, Y;
  for (int m = 0; m < P; ++m) {
    const Eigen::MatrixXd D = s.D[static_cast<size_t>(m) % s.D.size()];
    Eigen::Matrix3d A = Eigen::Matrix3d::Identity() + 0.3 * Eigen::Matrix3d::NullaryExpr([&] { return u(rng); });
    X.push_back(s.mesh.V + D);
    Y.push_back(s.mesh.V + D * A.transpose());
  }
  return ref->decompose_mappings(ref->deformation_gradients(s.rest, X), ref->deformation_gradients(s.rest, Y));
}

// #F x R mixing: dense soft rows, or one region per triangle.
Eigen::SparseMatrix<double, Eigen::RowMajor> mixing(Eigen::Index triangles, int R, bool dense, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.05, 1);
  std::vector<Eigen::Triplet<double>> entries;
  for (Eigen::Index i = 0; i < triangles; ++i) {
    if (!dense) {
      entries.emplace_back(static_cast<int>(i), static_cast<int>(i % R), 1.0);
      continue;
    }
    std::vector<double> row(static_cast<size_t>(R));
    double sum = 0;
    for (double& x : row) sum += (x = u(rng));
    for (int r = 0; r < R; ++r) entries.emplace_back(static_cast<int>(i), r, row[static_cast<size_t>(r)] / sum);
  }
  Eigen::SparseMatrix<double, Eigen::RowMajor> M(triangles, R);
  M.setFromTriplets(entries.begin(), entries.end());
  return M;
}

std::vector<Eigen::MatrixXd> region_weights(int shapes, int R, int P, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<Eigen::MatrixXd> W;
  for (int k = 0; k < shapes; ++k) W.push_back(Eigen::MatrixXd::NullaryExpr(R, P, [&] { return u(rng); }));
  return W;
}

std::string sci(double x) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.2e", x);
  return buffer;
}

}  // namespace

TEST(CpuBackend, TransferChainMatchesTheReferenceOnRandomShapes) {
  const Scene s = scene(24, 11, 3);
  auto ref = ks::make_reference_backend();
  auto fast = ks::make_cpu_backend();
  const ks::TransferChainData data{&s.rest, &s.mesh.V, &s.rest, &s.rows};
  std::vector<Eigen::MatrixXd> want, got;
  ref->transfer_chain(data)->rhs(s.D, want);
  fast->transfer_chain(data)->rhs(s.D, got);
  ASSERT_EQ(got.size(), s.D.size());
  double worst = 0;
  for (size_t k = 0; k < s.D.size(); ++k) {
    const auto Q = ref->deformation_gradients(s.rest, {s.mesh.V + s.D[k]})[0];
    worst =
        std::max(worst, scaled_error(got[k], want[k], corner_scale(s.rest, s.rows, identity_minus(Q, s.rest.valid))));
  }
  RecordProperty("max_scaled_error", sci(worst));
  EXPECT_LT(worst, kTransferTol);
}

TEST(CpuBackend, TransferChainFollowsRowsBetweenDifferentTriangles) {
  // Rows that pair each target triangle with another source triangle (as a
  // correspondence between characters does), so the source gradients' normal
  // column reaches the right-hand side.
  Scene s = scene(16, 5, 4);
  ks::TrianglePairs rows;
  const int m = static_cast<int>(s.mesh.F.rows());
  rows.target = Eigen::VectorXi::LinSpaced(m, 0, m - 1);
  rows.source.resize(m);
  for (int i = 0; i < m; ++i) rows.source(i) = (i * 7 + 3) % m;
  ks::index_pair_vertices(rows, s.mesh.F, static_cast<int>(s.mesh.V.rows()));
  // The source a sheared copy: its triangles' planes differ from the target's.
  Eigen::MatrixXd S0 = s.mesh.V;
  S0.col(2) += 0.3 * S0.col(0);
  const ks::RestFrames source = ks::compute_rest_frames(S0, s.mesh.F);
  auto ref = ks::make_reference_backend();
  auto fast = ks::make_cpu_backend();
  const ks::TransferChainData data{&source, &S0, &s.rest, &rows};
  std::vector<Eigen::MatrixXd> want, got;
  ref->transfer_chain(data)->rhs(s.D, want);
  fast->transfer_chain(data)->rhs(s.D, got);
  double worst = 0;
  for (size_t k = 0; k < s.D.size(); ++k) {
    const auto Q = ref->deformation_gradients(source, {S0 + s.D[k]})[0];
    worst = std::max(worst, scaled_error(got[k], want[k], corner_scale(s.rest, rows, identity_minus(Q, source.valid))));
  }
  RecordProperty("max_scaled_error", sci(worst));
  EXPECT_LT(worst, kTransferTol);
}

TEST(CpuBackend, ACollapsedSourceTriangleStaysFinite) {
  Scene s = scene(8, 1, 5);
  // Triangle 10 collapses onto its first vertex.
  for (int c = 1; c < 3; ++c)
    s.D[0].row(s.mesh.F(10, c)) =
        s.mesh.V.row(s.mesh.F(10, 0)) + s.D[0].row(s.mesh.F(10, 0)) - s.mesh.V.row(s.mesh.F(10, c));
  auto ref = ks::make_reference_backend();
  auto fast = ks::make_cpu_backend();
  const ks::TransferChainData data{&s.rest, &s.mesh.V, &s.rest, &s.rows};
  std::vector<Eigen::MatrixXd> want, got;
  ref->transfer_chain(data)->rhs(s.D, want);
  fast->transfer_chain(data)->rhs(s.D, got);
  ASSERT_TRUE(got[0].allFinite());
  const auto Q = ref->deformation_gradients(s.rest, {s.mesh.V + s.D[0]})[0];
  EXPECT_LT(scaled_error(got[0], want[0], corner_scale(s.rest, s.rows, identity_minus(Q, s.rest.valid))), kTransferTol);
}

TEST(CpuBackend, RetargetChainMatchesTheReferenceWithSoftAndHardBorders) {
  double worst_of_all = 0, worst_weight_of_all = 0;
  for (const bool dense : {true, false}) {
    for (const int P : {1, 5, 11}) {  // 11: past the specialised example counts
      SCOPED_TRACE(std::string(dense ? "soft" : "hard") + " borders, P = " + std::to_string(P));
      const Scene s = scene(20, 9, 6);
      const ks::MappingDecomposition maps = mappings(s, P, 7);
      const int R = 12;
      const auto M = mixing(s.mesh.F.rows(), R, dense, 8);
      const auto W = region_weights(static_cast<int>(s.D.size()), R, P, 9);
      const ks::RetargetChainData data{&s.rest, &s.mesh.V, &s.rows, &maps, &M};
      auto ref = ks::make_reference_backend();
      auto fast = ks::make_cpu_backend();
      std::vector<Eigen::MatrixXd> want, got, want_Wv, got_Wv;
      ref->retarget_chain(data)->rhs(s.D, W, want, want_Wv);
      fast->retarget_chain(data)->rhs(s.D, W, got, got_Wv);
      double worst = 0, worst_weight = 0;
      for (size_t k = 0; k < s.D.size(); ++k) {
        const Eigen::MatrixXd W_triangle = M * W[k];
        const auto J = ref->deformation_gradients(s.rest, {s.mesh.V + s.D[k]});
        const auto C = ref->blend_gradients(maps, {W_triangle}, J)[0];
        worst = std::max(worst,
                         scaled_error(got[k], want[k], corner_scale(s.rest, s.rows, identity_minus(C, s.rest.valid))));
        worst_weight = std::max(worst_weight, (got_Wv[k] - want_Wv[k]).cwiseAbs().maxCoeff());
      }
      worst_of_all = std::max(worst_of_all, worst);
      worst_weight_of_all = std::max(worst_weight_of_all, worst_weight);
      EXPECT_LT(worst, kRetargetTol);
      EXPECT_LT(worst_weight, kVertexWeightTol);
    }
  }
  RecordProperty("max_scaled_error", sci(worst_of_all));
  RecordProperty("max_vertex_weight_error", sci(worst_weight_of_all));
}

// simd::exp_nonpositive, the kernel's exponential, against the double
// exponential of the same float argument over its whole range: relative
// error below the 3e-7 its comment states; e^0 exactly 1; below -87, e^-87.
TEST(CpuBackend, KernelExponentialIsAccurateOverItsRange) {
  double worst = 0;
  std::mt19937 rng(31);
  std::uniform_real_distribution<float> u(-87.0f, 0.0f);
  for (int n = 0; n < 20000; ++n) {
    ks::simd::V x;
    for (int l = 0; l < ks::simd::kLanes; ++l) x[l] = n == 0 && l == 0 ? 0.0f : u(rng);
    const ks::simd::V e = ks::simd::exp_nonpositive(x);
    for (int l = 0; l < ks::simd::kLanes; ++l) {
      const double want = std::exp(static_cast<double>(x[l]));
      worst = std::max(worst, std::abs(e[l] - want) / want);
    }
  }
  RecordProperty("max_relative_error", sci(worst));
  EXPECT_LT(worst, 3e-7);
  EXPECT_EQ(ks::simd::exp_nonpositive(ks::simd::splat(0.0f))[0], 1.0f);
  const float floor = ks::simd::exp_nonpositive(ks::simd::splat(-1000.0f))[0];
  EXPECT_NEAR(floor, std::exp(-87.0), 1e-6 * std::exp(-87.0));
}

// A pose-space model (compute/pose_space.h) whose examples deform like the
// scene's shapes, scaled: the shapes then sit near the examples in the
// kernel's space and the weights mix for real. Every seventh triangle has no
// evidence (the chains skip it), the rest between 0.5 and 1.
ks::PoseSpaceModel pose_space_model(const Scene& s, int P) {
  auto ref = ks::make_reference_backend();
  ks::PoseSpaceModel model;
  model.examples = P;
  model.width = 0.5;
  const Eigen::Index m = s.mesh.F.rows();
  model.gradients.resize(m, 9 * P);
  for (int e = 0; e < P; ++e) {
    const Eigen::MatrixXd J =
        ref->deformation_gradients(s.rest, {s.mesh.V + (0.7 + 0.1 * e) * s.D[static_cast<size_t>(e) % s.D.size()]})[0];
    model.gradients.middleCols(9 * e, 9) = J;
  }
  model.evidence.resize(m);
  for (Eigen::Index i = 0; i < m; ++i) model.evidence(i) = i % 7 == 0 ? 0.0 : 0.5 + 0.25 * static_cast<double>(i % 3);
  return model;
}

// The reference's triangle weights of shape k (triangle_weights,
// compute/chains.h), with the pose-space weights mixed in when `pose`.
Eigen::MatrixXd reference_triangle_weights(const ks::RetargetChainData& data, const Eigen::MatrixXd& W,
                                           const Eigen::MatrixXd& D, bool pose) {
  const Eigen::MatrixXd J =
      pose ? ks::make_reference_backend()->deformation_gradients(*data.target, {*data.target_positions + D})[0]
           : Eigen::MatrixXd();
  return ks::triangle_weights(data, W, pose, J);
}

// With pose-space weights, on every other shape of a call: the float kernel
// (its exponentials by simd::exp_nonpositive) against the reference's mix.
TEST(CpuBackend, RetargetChainWithPoseSpaceWeightsMatchesTheReference) {
  double worst_of_all = 0, worst_weight_of_all = 0, largest_mix = 0;
  for (const int P : {1, 5, 11}) {
    SCOPED_TRACE("P = " + std::to_string(P));
    const Scene s = scene(20, 8, 6);
    const ks::MappingDecomposition maps = mappings(s, P, 7);
    const int R = 12;
    const auto M = mixing(s.mesh.F.rows(), R, true, 8);
    const auto W = region_weights(static_cast<int>(s.D.size()), R, P, 9);
    const ks::PoseSpaceModel model = pose_space_model(s, P);
    const ks::RetargetChainData data{&s.rest, &s.mesh.V, &s.rows, &maps, &M, &model, 0.5};
    std::vector<uint8_t> pose(s.D.size());
    for (size_t k = 0; k < pose.size(); ++k) pose[k] = k % 2;
    auto ref = ks::make_reference_backend();
    auto fast = ks::make_cpu_backend();
    std::vector<Eigen::MatrixXd> want, got, want_Wv, got_Wv;
    ref->retarget_chain(data)->rhs(s.D, W, pose, want, want_Wv);
    fast->retarget_chain(data)->rhs(s.D, W, pose, got, got_Wv);
    double worst = 0, worst_weight = 0;
    for (size_t k = 0; k < s.D.size(); ++k) {
      const Eigen::MatrixXd W_triangle = reference_triangle_weights(data, W[k], s.D[k], pose[k] != 0);
      largest_mix = std::max(largest_mix, (W_triangle - M * W[k]).cwiseAbs().maxCoeff());
      const auto J = ref->deformation_gradients(s.rest, {s.mesh.V + s.D[k]});
      const auto C = ref->blend_gradients(maps, {W_triangle}, J)[0];
      worst =
          std::max(worst, scaled_error(got[k], want[k], corner_scale(s.rest, s.rows, identity_minus(C, s.rest.valid))));
      worst_weight = std::max(worst_weight, (got_Wv[k] - want_Wv[k]).cwiseAbs().maxCoeff());
    }
    worst_of_all = std::max(worst_of_all, worst);
    worst_weight_of_all = std::max(worst_weight_of_all, worst_weight);
    EXPECT_LT(worst, kRetargetTol);
    EXPECT_LT(worst_weight, kVertexWeightTol);
  }
  // The pose-space weights moved the triangle weights: the test compares a mix.
  EXPECT_GT(largest_mix, 0.05);
  RecordProperty("max_scaled_error", sci(worst_of_all));
  RecordProperty("max_vertex_weight_error", sci(worst_weight_of_all));
  RecordProperty("largest_pose_space_change", sci(largest_mix));
}

TEST(CpuBackend, DecompositionMatchesTheReference) {
  const Scene s = scene(18, 6, 10);
  auto ref = ks::make_reference_backend();
  auto fast = ks::make_cpu_backend();
  std::vector<Eigen::MatrixXd> X, Y;
  for (size_t k = 0; k < s.D.size(); ++k) {
    X.push_back(s.mesh.V + s.D[k]);
    Y.push_back(s.mesh.V + 1.2 * s.D[k] + 0.5 * s.D[(k + 1) % s.D.size()]);
  }
  auto S = ref->deformation_gradients(s.rest, X);
  const auto T = ref->deformation_gradients(s.rest, Y);
  // A degenerate gradient (a collapsed triangle's): flagged and the identity
  // on both backends.
  S[0].row(3).setZero();
  const auto want = ref->decompose_mappings(S, T), got = fast->decompose_mappings(S, T);
  ASSERT_EQ(got.examples(), want.examples());
  for (int m = 0; m < want.examples(); ++m) {
    EXPECT_EQ(got.flagged[m], want.flagged[m]);
    EXPECT_LT((got.quat[m] - want.quat[m]).cwiseAbs().maxCoeff(), kDecompositionTol);
    EXPECT_LT((got.log_sym[m] - want.log_sym[m]).cwiseAbs().maxCoeff(), kDecompositionTol);
  }
  EXPECT_GT(std::count(got.flagged[0].begin(), got.flagged[0].end(), 1), 0);

  // The fast split takes triangles four at a time: a count that leaves a
  // partial last block gives the same rows.
  std::vector<Eigen::MatrixXd> S_odd, T_odd;
  for (size_t m = 0; m < S.size(); ++m) {
    S_odd.push_back(S[m].topRows(S[m].rows() - 3));
    T_odd.push_back(T[m].topRows(T[m].rows() - 3));
  }
  const auto odd = fast->decompose_mappings(S_odd, T_odd);
  for (int m = 0; m < want.examples(); ++m) {
    const Eigen::Index rows = S_odd[static_cast<size_t>(m)].rows();
    ASSERT_EQ(odd.quat[m].rows(), rows);
    EXPECT_EQ(odd.quat[m], got.quat[m].topRows(rows));
    EXPECT_EQ(odd.log_sym[m], got.log_sym[m].topRows(rows));
  }
}

TEST(CpuBackend, RetargetOfTheBundledFaceIsWithinTheBarOfTheReference) {
  const std::string dir = std::string(KEYSMITH_SOURCE_DIR) + "/examples/ict_face";
  const ks::BlendshapeSet source = ks::read_gltf(dir + "/source.glb");
  const ks::BlendshapeSet target = ks::read_gltf(dir + "/target.glb");
  const auto names = ks::match_names(source.names, target.names, std::nullopt);
  auto ref = ks::make_reference_backend();
  auto fast = ks::make_cpu_backend();
  const double diagonal = ks::bounding_box_diagonal(target.neutral.V);
  double worst = 0;
  // The defaults (the amplitude on plain transfer), the mappings with one
  // region, then with 18 automatic regions with soft borders, whose weights
  // vary from triangle to triangle.
  for (const int run : {0, 1, 2}) {
    ks::JobOptions options;
    if (run > 0) options.correction = ks::Correction::mapping;
    options.automatic_regions = run == 2;
    const ks::JobResult want = ks::run_retarget(source, "s", target, "t", names, nullptr, nullptr, *ref, options);
    const ks::JobResult got = ks::run_retarget(source, "s", target, "t", names, nullptr, nullptr, *fast, options);
    ASSERT_EQ(got.shapes.size(), want.shapes.size());
    for (size_t k = 0; k < want.shapes.size(); ++k)
      worst = std::max(worst, (got.shapes[k].X - want.shapes[k].X).rowwise().norm().maxCoeff() / diagonal);
  }
  RecordProperty("max_vertex_error_of_diagonal", sci(worst));
  EXPECT_LT(worst, kJobTol);
}

TEST(CpuBackend, ResultsDependOnNeitherBatchSizeNorThreadCount) {
  const std::string dir = std::string(KEYSMITH_SOURCE_DIR) + "/examples/ict_face";
  const ks::BlendshapeSet source = ks::read_gltf(dir + "/source.glb");
  const ks::BlendshapeSet target = ks::read_gltf(dir + "/target.glb");
  const auto names = ks::match_names(source.names, target.names, std::nullopt);
  auto fast = ks::make_cpu_backend();
  ks::JobOptions options;
  options.correction = ks::Correction::mapping;  // the chain batches its shapes; the amplitude does not
  options.batch_size = 32;
  const ks::JobResult whole = ks::run_retarget(source, "s", target, "t", names, nullptr, nullptr, *fast, options);
  options.batch_size = 3;
  ks::ThreadPool::instance().set_threads(1);
  const ks::JobResult small = ks::run_retarget(source, "s", target, "t", names, nullptr, nullptr, *fast, options);
  ks::ThreadPool::instance().set_threads(3);
  const ks::JobResult three = ks::run_retarget(source, "s", target, "t", names, nullptr, nullptr, *fast, options);
  ks::ThreadPool::instance().set_threads(0);
  ASSERT_EQ(small.shapes.size(), whole.shapes.size());
  for (size_t k = 0; k < whole.shapes.size(); ++k) {
    EXPECT_EQ(small.shapes[k].X, whole.shapes[k].X) << whole.shapes[k].name;
    EXPECT_EQ(three.shapes[k].X, whole.shapes[k].X) << whole.shapes[k].name;
    EXPECT_EQ(small.shapes[k].weights, whole.shapes[k].weights) << whole.shapes[k].name;
  }
}
