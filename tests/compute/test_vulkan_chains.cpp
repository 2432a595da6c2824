// The Vulkan backend's native chains (compute/chains.h) against the
// composition of the double reference's kernels (composed_transfer_chain,
// composed_retarget_chain on the CPU reference: the oracle), on seeded random
// input and on the bundled ICT face; batches split into chunks, partial
// chunks, the discrete GPU's staging path (forced on lavapipe), empty batches
// and no examples. Runs on any Vulkan device, lavapipe in CI; without one it
// skips, unless KEYSMITH_REQUIRE_VULKAN=1.
#include <gtest/gtest.h>

#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "compute/chains.h"
#include "compute/kernels.h"
#include "compute/math/triangle_math.h"
#include "compute/vulkan/vulkan_backend.h"
#include "host/io/blendshape_io.h"
#include "tests/compute/vulkan_test_support.h"

namespace keysmith {
namespace {

using namespace vulkan_test;
using Mixing = Eigen::SparseMatrix<double, Eigen::RowMajor>;

// Tolerances. The chains run in float (eps = 6e-8) against double, in
// displacement form: each right-hand side entry sums terms dQ g_c (transfer)
// or C g_c (retarget, C = Blend J - I) over the rows at a vertex, and float
// rounds each term relative to its own scale, so the bound is relative to the
// sum over the rows of |g_c|_1 times that scale (as kRhsTol of
// test_vulkan_kernels.cpp), never to the identity's:
//   transfer: |dQ_j| + |D|_j |V^-1_j|, D rounded to float costs eps |D| in
//             each edge change;
//   retarget: |C_i| + |Blend_i - I| + |Blend_i| |D|_i |G_i|, the blend's own
//             rounding is relative to its change from the identity.
// Each bound is about 10x the largest error measured on lavapipe (random /
// bundled ICT face), which the tests record as properties: transfer 8.2e-7 /
// 4.1e-7 (the random shapes move their grid by up to 3x its size, so |D|
// dominates), retarget 7.7e-8 / 1.2e-7. A deformed triangle that collapses
// exactly in double is, after D's rounding, a float sliver about eps |D|
// wide: its normal column sqrt|c'| then differs from the reference's zero by
// about sqrt(eps |D| |e|), bounded (the column vanishes continuously) but
// above eps; the random transfer holds one such row (measured there 2e-6 of
// the term, inside the bound of its vertex).
constexpr double kTransferChainTol = 1e-5;
constexpr double kRetargetChainTol = 2e-6;
// Vertex weights: means of triangle weights in [0, 1] (mixing rows sum to 1),
// float sums of a handful of terms: absolute. Measured 1.4e-7 / 1.7e-7.
constexpr double kVertexWeightTol = 2e-6;

// The oracle's own error: it forms dQ = J - I and Blend J - I from full
// gradients in double, so a triangle that does not move carries about 1e-16
// (the identity's rounding) where the chain's delta form gives exactly 0.
// In the scale, 1e-9 makes that 1e-15 after the tolerances: noise of the
// oracle, never a failure of the chain.
constexpr double kReferenceFloor = 1e-9;

// |D|_i: the largest displacement entry of triangle i's vertices.
double triangle_displacement(const Eigen::MatrixXd& D, const Eigen::MatrixXi& F, Eigen::Index i) {
  double d = 0;
  for (int c = 0; c < 3; ++c) d = std::max(d, D.row(F(i, c)).cwiseAbs().maxCoeff());
  return d;
}

// Sum over the rows at vertex v of scale(source triangle) |g_corner|_1 (see
// the tolerances above).
template <class Scale>
double rows_error(const RestFrames& target, const TrianglePairs& rows, const Eigen::MatrixXd& got,
                  const Eigen::MatrixXd& expected, Scale&& scale) {
  return max_scaled_error(got, expected, [&](Eigen::Index v) {
    double s = 0;
    for (int e = rows.vertex_rows_offset[v]; e < rows.vertex_rows_offset[v + 1]; ++e) {
      const int p = rows.vertex_rows_row[static_cast<size_t>(e)];
      const int c = rows.vertex_rows_corner[static_cast<size_t>(e)];
      const Eigen::RowVectorXd r = target.Vinv.row(rows.target[p]);
      const Eigen::Vector3d r1(r(0), r(1), r(2)), r2(r(3), r(4), r(5));
      const Eigen::Vector3d g = c == 1 ? r1 : c == 2 ? r2 : Eigen::Vector3d(-(r1 + r2));
      s += scale(rows.source[p]) * g.cwiseAbs().sum();
    }
    return std::max(s, 1e-30);
  });
}

// The transfer chain of gpu() against the reference's composed chain.
double transfer_chain_error(const TransferChainData& data, const std::vector<Eigen::MatrixXd>& D) {
  std::vector<Eigen::MatrixXd> got, expected;
  gpu().transfer_chain(data)->rhs(D, got);
  composed_transfer_chain(cpu(), data)->rhs(D, expected);
  EXPECT_EQ(got.size(), D.size());
  std::vector<Eigen::MatrixXd> X;
  for (const Eigen::MatrixXd& d : D) X.push_back(*data.source_positions + d);
  const std::vector<Eigen::MatrixXd> Q = cpu().deformation_gradients(*data.source, X);
  double worst = 0;
  for (size_t k = 0; k < D.size(); ++k) {
    worst =
        worse(worst, rows_error(*data.target, *data.rows, got[k], expected[k], [&](int j) {
                Eigen::RowVectorXd dQ = Q[k].row(j);
                if (data.source->valid[static_cast<size_t>(j)]) dQ(0) -= 1, dQ(4) -= 1, dQ(8) -= 1;
                return kReferenceFloor + dQ.cwiseAbs().maxCoeff() +
                       triangle_displacement(D[k], data.source->F, j) * data.source->Vinv.row(j).cwiseAbs().maxCoeff();
              }));
  }
  return worst;
}

struct RetargetErrors {
  double rhs = 0, weights = 0;
};

// The chain's triangle weights of shape k on the CPU reference
// (triangle_weights, compute/chains.h).
Eigen::MatrixXd reference_triangle_weights(const RetargetChainData& data, const std::vector<uint8_t>& pose, size_t k,
                                           const Eigen::MatrixXd& W, const Eigen::MatrixXd& D) {
  const bool mixed = uses_pose_space(data, pose, k);
  const Eigen::MatrixXd J =
      mixed ? cpu().deformation_gradients(*data.target, {*data.target_positions + D})[0] : Eigen::MatrixXd();
  return triangle_weights(data, W, mixed, J);
}

RetargetErrors retarget_chain_error(const RetargetChainData& data, const std::vector<Eigen::MatrixXd>& D,
                                    const std::vector<Eigen::MatrixXd>& W, const std::vector<uint8_t>& pose = {}) {
  std::vector<Eigen::MatrixXd> got, got_weights, expected, expected_weights;
  gpu().retarget_chain(data)->rhs(D, W, pose, got, got_weights);
  composed_retarget_chain(cpu(), data)->rhs(D, W, pose, expected, expected_weights);
  EXPECT_EQ(got.size(), D.size());
  EXPECT_EQ(got_weights.size(), D.size());
  const RestFrames& rest = *data.target;
  const Eigen::Index m = rest.F.rows();
  RetargetErrors errors;
  for (size_t k = 0; k < D.size(); ++k) {
    // Blend_i (the blend of identity gradients) and C_i = Blend_i J_i - I.
    const Eigen::MatrixXd W_triangle = reference_triangle_weights(data, pose, k, W[k], D[k]);
    Eigen::MatrixXd identity = Eigen::MatrixXd::Zero(m, 9);
    identity.col(0).setOnes(), identity.col(4).setOnes(), identity.col(8).setOnes();
    const Eigen::MatrixXd blend = cpu().blend_gradients(*data.maps, {W_triangle}, {identity})[0];
    const Eigen::MatrixXd J = cpu().deformation_gradients(rest, {*data.target_positions + D[k]})[0];
    const Eigen::MatrixXd C = cpu().blend_gradients(*data.maps, {W_triangle}, {J})[0] - identity;
    errors.rhs = worse(errors.rhs, rows_error(rest, *data.rows, got[k], expected[k], [&](int i) {
                         return kReferenceFloor + C.row(i).cwiseAbs().maxCoeff() +
                                (blend.row(i) - identity.row(i)).cwiseAbs().maxCoeff() +
                                blend.row(i).cwiseAbs().maxCoeff() * triangle_displacement(D[k], rest.F, i) *
                                    rest.Vinv.row(i).leftCols(6).cwiseAbs().maxCoeff();
                       }));
    EXPECT_EQ(got_weights[k].rows(), expected_weights[k].rows());
    EXPECT_EQ(got_weights[k].cols(), expected_weights[k].cols());
    if (got_weights[k].size() > 0)
      errors.weights = worse(errors.weights, max_abs_error(got_weights[k], expected_weights[k]));
  }
  return errors;
}

// Hard borders: each triangle its region's row (one entry per row).
Mixing hard_mixing(const Eigen::VectorXi& triangle_region, int regions) {
  Mixing M(triangle_region.size(), regions);
  std::vector<Eigen::Triplet<double>> entries;
  for (Eigen::Index i = 0; i < triangle_region.size(); ++i) entries.emplace_back(i, triangle_region(i), 1.0);
  M.setFromTriplets(entries.begin(), entries.end());
  return M;
}

// Soft borders: a Gaussian of the distance between triangle centroids and
// region centres, rows normalised to 1 (docs/method.md, "Soft region
// borders", in miniature); entries below 1e-6 dropped, so rows touch most but
// not all regions.
Mixing soft_mixing(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const Eigen::VectorXi& triangle_region,
                   int regions, double sigma) {
  Eigen::MatrixXd centroid(F.rows(), 3), centre = Eigen::MatrixXd::Zero(regions, 3);
  Eigen::VectorXd count = Eigen::VectorXd::Zero(regions);
  for (Eigen::Index i = 0; i < F.rows(); ++i) {
    centroid.row(i) = (V.row(F(i, 0)) + V.row(F(i, 1)) + V.row(F(i, 2))) / 3.0;
    centre.row(triangle_region(i)) += centroid.row(i), count(triangle_region(i)) += 1;
  }
  for (int r = 0; r < regions; ++r) centre.row(r) /= std::max(1.0, count(r));
  std::vector<Eigen::Triplet<double>> entries;
  for (Eigen::Index i = 0; i < F.rows(); ++i) {
    Eigen::VectorXd a(regions);
    for (int r = 0; r < regions; ++r)
      a(r) = count(r) > 0 ? std::exp(-(centroid.row(i) - centre.row(r)).squaredNorm() / (2 * sigma * sigma)) : 0.0;
    a /= a.sum();
    double kept = 0;
    for (int r = 0; r < regions; ++r) kept += a(r) >= 1e-6 ? a(r) : 0.0;
    for (int r = 0; r < regions; ++r)
      if (a(r) >= 1e-6) entries.emplace_back(i, r, a(r) / kept);
  }
  Mixing M(F.rows(), regions);
  M.setFromTriplets(entries.begin(), entries.end());
  return M;
}

// Between the two: each triangle 0.7 of its region and 0.3 of the next, so
// sparse rows of two entries (the dense layout needs half the entries).
Mixing two_region_mixing(const Eigen::VectorXi& triangle_region, int regions) {
  Mixing M(triangle_region.size(), regions);
  std::vector<Eigen::Triplet<double>> entries;
  for (Eigen::Index i = 0; i < triangle_region.size(); ++i) {
    entries.emplace_back(i, triangle_region(i), 0.7);
    entries.emplace_back(i, (triangle_region(i) + 1) % regions, 0.3);
  }
  M.setFromTriplets(entries.begin(), entries.end());
  return M;
}

Eigen::VectorXi random_labels(Eigen::Index triangles, int regions, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> region(0, regions - 1);
  return Eigen::VectorXi::NullaryExpr(triangles, [&] { return region(rng); });
}

// Rows between two meshes of different topology, as a correspondence gives
// them (§1): every valid target triangle takes one or two random source
// triangles, and every 7th none; the first one also takes `also`.
TrianglePairs random_rows(const RestFrames& target, int vertices, int sources, int also, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> source(0, sources - 1), copies(0, 1);
  std::vector<int> src{also}, tgt{0};
  for (int i = 0; i < target.F.rows(); ++i) {
    if (!target.valid[static_cast<size_t>(i)] || i % 7 == 3) continue;
    for (int c = 0; c <= copies(rng); ++c) src.push_back(source(rng)), tgt.push_back(i);
  }
  TrianglePairs rows;
  rows.source = Eigen::Map<Eigen::VectorXi>(src.data(), static_cast<Eigen::Index>(src.size()));
  rows.target = Eigen::Map<Eigen::VectorXi>(tgt.data(), static_cast<Eigen::Index>(tgt.size()));
  index_pair_vertices(rows, target.F, vertices);
  return rows;
}

std::vector<Eigen::MatrixXd> displacements(const Shapes& s) {
  std::vector<Eigen::MatrixXd> D;
  for (const Eigen::MatrixXd& X : s.X) D.push_back(X - s.V);
  return D;
}

// ---- random input -----------------------------------------------------------

TEST(VulkanChains, TransferChainMatchesComposedReferenceOnRandomShapes) {
  REQUIRE_VULKAN_DEVICE();
  // The source has a degenerate rest triangle, and its last shape collapses
  // triangle 2 (nx - 1) (vertex nx onto nx + 1; docs/method.md §0: a zero
  // normal column, dn = -n), which a row takes.
  const int nx = 23;
  const Shapes source = random_shapes(nx, 17, 7, 21), target = random_shapes(19, 21, 1, 22);
  const RestFrames source_rest = compute_rest_frames(source.V, source.F),
                   target_rest = compute_rest_frames(target.V, target.F);
  const TrianglePairs rows =
      random_rows(target_rest, static_cast<int>(target.V.rows()), static_cast<int>(source.F.rows()), 2 * (nx - 1), 23);
  const TransferChainData data{&source_rest, &source.V, &target_rest, &rows};
  const double error = transfer_chain_error(data, displacements(source));
  RecordProperty("max_scaled_error", sci(error));
  EXPECT_LT(error, kTransferChainTol);
}

// The random retarget of the chain tests: shapes, P = 5 random mappings
// (three of each example's triangles flagged, so the identity), decomposed by
// the reference so that both chains blend the same ones, R = 6 random
// regions and region weights.
struct RandomRetarget {
  static constexpr int P = 5, R = 6;
  Shapes s = random_shapes(26, 20, 6, 24);
  RestFrames rest = compute_rest_frames(s.V, s.F);
  TrianglePairs rows = identity_pairs(rest, static_cast<int>(s.V.rows()));
  int m = static_cast<int>(s.F.rows());
  MappingDecomposition maps;
  Eigen::VectorXi labels = random_labels(m, R, 26);
  std::vector<Eigen::MatrixXd> W = random_weights(static_cast<int>(s.X.size()), R, P, 27);
  std::vector<Eigen::MatrixXd> D = displacements(s);
  RandomRetarget() {
    std::vector<Eigen::MatrixXd> S, T;
    random_training(P, m, 25, S, T);
    maps = cpu().decompose_mappings(S, T);
  }
};

// The errors of one mixing kind, recorded as test properties and held to the
// chain's tolerances.
void expect_within_tolerance(const std::string& kind, const RetargetErrors& errors) {
  ::testing::Test::RecordProperty(kind + "_rhs_error", sci(errors.rhs));
  ::testing::Test::RecordProperty(kind + "_weight_error", sci(errors.weights));
  EXPECT_LT(errors.rhs, kRetargetChainTol) << kind << " borders";
  EXPECT_LT(errors.weights, kVertexWeightTol) << kind << " borders";
}

TEST(VulkanChains, RetargetChainMatchesComposedReferenceOnRandomInput) {
  REQUIRE_VULKAN_DEVICE();
  const RandomRetarget r;
  // Hard borders and two regions per row take the sparse layout, soft
  // borders (every region in every row) the dense one.
  for (const std::string kind : {"hard", "two", "soft"}) {
    const Mixing mixing = kind == "hard"  ? hard_mixing(r.labels, r.R)
                          : kind == "two" ? two_region_mixing(r.labels, r.R)
                                          : soft_mixing(r.s.V, r.s.F, r.labels, r.R, 4.0);
    const RetargetChainData data{&r.rest, &r.s.V, &r.rows, &r.maps, &mixing};
    expect_within_tolerance(kind, retarget_chain_error(data, r.D, r.W));
  }
}

// With pose-space weights (compute/pose_space.h) on every other shape: a
// model whose examples deform as the shapes do, scaled, so that the kernel
// mixes for real; every fifth triangle without evidence (skipped). The float
// kernel's exponents, squared distances d over h^2, carry an absolute error
// of about eps |d|: the shapes are scaled to a face's range, within a few
// kernel widths of the examples (d below about 4 here; at full size, d up to
// 40, the vertex weights differ by 1e-5).
TEST(VulkanChains, RetargetChainWithPoseSpaceWeightsMatchesComposedReference) {
  REQUIRE_VULKAN_DEVICE();
  RandomRetarget r;
  const int P = r.P, m = r.m;
  for (Eigen::MatrixXd& d : r.D) d *= 0.3;
  PoseSpaceModel model;
  model.examples = P;
  model.width = 0.5;
  model.gradients.resize(m, 9 * P);
  for (int e = 0; e < P; ++e)
    model.gradients.middleCols(9 * e, 9) =
        cpu().deformation_gradients(r.rest, {r.s.V + (0.7 + 0.1 * e) * r.D[static_cast<size_t>(e) % r.D.size()]})[0];
  model.evidence.resize(m);
  for (int i = 0; i < m; ++i) model.evidence(i) = i % 5 == 0 ? 0.0 : 0.6 + 0.2 * (i % 2);
  std::vector<uint8_t> pose(r.D.size());
  for (size_t k = 0; k < pose.size(); ++k) pose[k] = k % 2;
  for (const std::string kind : {"hard", "soft"}) {
    const Mixing mixing = kind == "hard" ? hard_mixing(r.labels, r.R) : soft_mixing(r.s.V, r.s.F, r.labels, r.R, 4.0);
    const RetargetChainData data{&r.rest, &r.s.V, &r.rows, &r.maps, &mixing, &model, 0.5};
    double largest_mix = 0;
    for (size_t k = 0; k < r.D.size(); ++k)
      largest_mix =
          std::max(largest_mix,
                   (reference_triangle_weights(data, pose, k, r.W[k], r.D[k]) - mixing * r.W[k]).cwiseAbs().maxCoeff());
    EXPECT_GT(largest_mix, 0.05) << "the pose-space weights move the triangle weights";
    expect_within_tolerance(kind, retarget_chain_error(data, r.D, r.W, pose));
  }
}

// Without examples the blend is the identity: the retarget's right-hand side
// is the target's own A^T (J - I), and there are no vertex weights.
TEST(VulkanChains, RetargetChainWithoutExamplesAndEmptyBatches) {
  REQUIRE_VULKAN_DEVICE();
  const Shapes s = random_shapes(9, 8, 3, 28);
  const RestFrames rest = compute_rest_frames(s.V, s.F);
  const TrianglePairs rows = identity_pairs(rest, static_cast<int>(s.V.rows()));
  const MappingDecomposition none;
  const Mixing mixing = hard_mixing(Eigen::VectorXi::Zero(s.F.rows()), 1);
  const RetargetChainData data{&rest, &s.V, &rows, &none, &mixing};
  const std::vector<Eigen::MatrixXd> D = displacements(s), W(D.size(), Eigen::MatrixXd(1, 0));
  const RetargetErrors errors = retarget_chain_error(data, D, W);
  EXPECT_LT(errors.rhs, kRetargetChainTol);
  const auto chain = gpu().retarget_chain(data);
  std::vector<Eigen::MatrixXd> rhs(2), weights(2);
  chain->rhs(D, W, rhs, weights);
  EXPECT_EQ(weights[0].rows(), s.V.rows());
  EXPECT_EQ(weights[0].cols(), 0);
  chain->rhs({}, {}, rhs, weights);
  EXPECT_TRUE(rhs.empty());
  EXPECT_TRUE(weights.empty());

  const TransferChainData transfer{&rest, &s.V, &rest, &rows};
  const auto transfer_chain = gpu().transfer_chain(transfer);
  transfer_chain->rhs({}, rhs);
  EXPECT_TRUE(rhs.empty());
  // A zero displacement has no gradient change at all.
  transfer_chain->rhs({Eigen::MatrixXd::Zero(s.V.rows(), 3)}, rhs);
  ASSERT_EQ(rhs.size(), 1u);
  EXPECT_TRUE(rhs[0].isZero(0));
}

// What a shader would index with is checked first, as for the single kernels.
TEST(VulkanChains, MalformedInputIsRefused) {
  REQUIRE_VULKAN_DEVICE();
  const Shapes s = random_shapes(6, 5, 1, 29);
  const RestFrames rest = compute_rest_frames(s.V, s.F);
  const TrianglePairs rows = identity_pairs(rest, static_cast<int>(s.V.rows()));
  const Eigen::MatrixXd too_few = s.V.topRows(s.V.rows() - 1);
  EXPECT_THROW(gpu().transfer_chain({&rest, &too_few, &rest, &rows}), std::invalid_argument);
  const TransferChainData data{&rest, &s.V, &rest, &rows};
  std::vector<Eigen::MatrixXd> rhs, weights;
  EXPECT_THROW(gpu().transfer_chain(data)->rhs({too_few}, rhs), std::invalid_argument);
  const MappingDecomposition none;
  const Mixing mixing = hard_mixing(Eigen::VectorXi::Zero(s.F.rows()), 2);
  const auto chain = gpu().retarget_chain({&rest, &s.V, &rows, &none, &mixing});
  EXPECT_THROW(chain->rhs({s.X[0] - s.V}, {Eigen::MatrixXd(1, 0)}, rhs, weights), std::invalid_argument)
      << "weights of 1 region where the mixing has 2";
}

// ---- chunks and staging --------------------------------------------------------

std::unique_ptr<KernelBackend> backend_with(size_t max_buffer_bytes, bool force_staging) {
  VulkanOptions options;
  options.max_buffer_bytes = max_buffer_bytes;
  options.force_staging = force_staging;
  return make_vulkan_backend(options);
}

// A chunk changes which submission computes a shape, never how, and the
// staging path only where the same floats travel: every result must be
// bitwise that of one direct chunk. 192 KiB buffers take 3 shapes of 1683
// triangles (60.6 kB of changes each) and all the static data, so 11 shapes
// run as 3 + 3 + 3 + 2 through both staging slots; a first call of 2 shapes
// makes the buffers grow on the second. Bitwise equality with the default
// backend also shows the chains stayed native (the composed chain rounds
// elsewhere).
TEST(VulkanChains, ChunksAndStagingGiveBitwiseTheSameResults) {
  REQUIRE_VULKAN_DEVICE();
  const Shapes s = random_shapes(30, 30, 11, 30);
  const RestFrames rest = compute_rest_frames(s.V, s.F);
  const TrianglePairs rows = identity_pairs(rest, static_cast<int>(s.V.rows()));
  const int P = 2, R = 4, m = static_cast<int>(s.F.rows());
  std::vector<Eigen::MatrixXd> S, T;
  random_training(P, m, 31, S, T);
  const MappingDecomposition maps = cpu().decompose_mappings(S, T);
  const Mixing mixing = soft_mixing(s.V, s.F, random_labels(m, R, 32), R, 6.0);
  const auto W = random_weights(11, R, P, 33);
  const std::vector<Eigen::MatrixXd> D = displacements(s);
  const TransferChainData transfer{&rest, &s.V, &rest, &rows};
  const RetargetChainData retarget{&rest, &s.V, &rows, &maps, &mixing};

  std::vector<Eigen::MatrixXd> rhs, weights, transfer_rhs;
  gpu().retarget_chain(retarget)->rhs(D, W, rhs, weights);
  gpu().transfer_chain(transfer)->rhs(D, transfer_rhs);
  const std::vector<Eigen::MatrixXd> first_D(D.begin(), D.begin() + 2), first_W(W.begin(), W.begin() + 2);
  for (const auto& [bytes, staging] : {std::pair<size_t, bool>{192 << 10, false}, {192 << 10, true}, {0, true}}) {
    SCOPED_TRACE("max_buffer_bytes " + std::to_string(bytes) + (staging ? ", staging" : ", direct"));
    const auto backend = backend_with(bytes, staging);
    const auto retarget_chain = backend->retarget_chain(retarget);
    const auto transfer_chain = backend->transfer_chain(transfer);
    std::vector<Eigen::MatrixXd> got, got_weights;
    retarget_chain->rhs(first_D, first_W, got, got_weights);
    ASSERT_EQ(got.size(), 2u);
    EXPECT_EQ(got[1], rhs[1]);
    retarget_chain->rhs(D, W, got, got_weights);
    ASSERT_EQ(got.size(), D.size());
    for (size_t k = 0; k < D.size(); ++k) {
      EXPECT_EQ(got[k], rhs[k]) << "shape " << k;
      EXPECT_EQ(got_weights[k], weights[k]) << "shape " << k;
    }
    transfer_chain->rhs(first_D, got);
    EXPECT_EQ(got[0], transfer_rhs[0]);
    transfer_chain->rhs(D, got);
    ASSERT_EQ(got.size(), D.size());
    for (size_t k = 0; k < D.size(); ++k) EXPECT_EQ(got[k], transfer_rhs[k]) << "shape " << k;
  }
}

// ---- real input: the bundled ICT face ----------------------------------------

// The bundled example's source and target (ICT identity 000 and the generic
// neutral, the face area, one topology): the transfer on the identity rows,
// and the retarget with each of 5 source expressions mapped onto the target's
// own (f = T S^-1 close to the identity, as real examples are), 18 regions of
// a grid, soft and hard borders.
TEST(VulkanChainsRealData, ChainsMatchComposedReferenceOnIctFace) {
  REQUIRE_VULKAN_DEVICE();
  const std::string dir = KEYSMITH_SOURCE_DIR "/examples/ict_face";
  const BlendshapeSet source = read_gltf(dir + "/source.glb"), target = read_gltf(dir + "/target.glb");
  const RestFrames source_rest = compute_rest_frames(source.neutral.V, source.neutral.F);
  const RestFrames target_rest = compute_rest_frames(target.neutral.V, target.neutral.F);
  const TrianglePairs rows = identity_pairs(target_rest, target.vertex_count());
  std::vector<Eigen::MatrixXd> D_source, D_target;
  for (const Eigen::MatrixXd& X : source.shapes) D_source.push_back(X - source.neutral.V);
  for (const Eigen::MatrixXd& X : target.shapes) D_target.push_back(X - target.neutral.V);

  const double transfer = transfer_chain_error({&source_rest, &source.neutral.V, &target_rest, &rows}, D_source);
  RecordProperty("transfer_error", sci(transfer));
  EXPECT_LT(transfer, kTransferChainTol);

  const int P = 5, R = 18;
  ASSERT_GE(source.shape_count(), P);
  const auto source_J = cpu().deformation_gradients(source_rest, {source.shapes.begin(), source.shapes.begin() + P});
  const auto target_J = cpu().deformation_gradients(target_rest, {target.shapes.begin(), target.shapes.begin() + P});
  const MappingDecomposition maps = cpu().decompose_mappings(source_J, target_J);
  const Eigen::MatrixXd& V = target.neutral.V;
  const Eigen::RowVector3d lo = V.colwise().minCoeff(), hi = V.colwise().maxCoeff();
  Eigen::VectorXi labels(target.triangle_count());
  for (int i = 0; i < target.triangle_count(); ++i) {
    Eigen::RowVector3d c = Eigen::RowVector3d::Zero();
    for (int k = 0; k < 3; ++k) c += V.row(target.neutral.F(i, k)) / 3.0;
    const int bx = std::min(5, static_cast<int>(6 * (c(0) - lo(0)) / (hi(0) - lo(0))));
    const int by = std::min(2, static_cast<int>(3 * (c(1) - lo(1)) / (hi(1) - lo(1))));
    labels(i) = 3 * bx + by;
  }
  const auto W = random_weights(target.shape_count(), R, P, 34);
  for (const bool soft : {false, true}) {
    const Mixing mixing =
        soft ? soft_mixing(V, target.neutral.F, labels, R, 0.3 * (hi - lo).norm()) : hard_mixing(labels, R);
    const RetargetErrors errors = retarget_chain_error({&target_rest, &V, &rows, &maps, &mixing}, D_target, W);
    RecordProperty(soft ? "soft_rhs_error" : "hard_rhs_error", sci(errors.rhs));
    RecordProperty(soft ? "soft_weight_error" : "hard_weight_error", sci(errors.weights));
    EXPECT_LT(errors.rhs, kRetargetChainTol) << (soft ? "soft" : "hard") << " borders";
    EXPECT_LT(errors.weights, kVertexWeightTol) << (soft ? "soft" : "hard") << " borders";
  }
}

}  // namespace
}  // namespace keysmith
