// Every kernel of the Vulkan backend against the double-precision CPU
// reference (the oracle, compute/cpu), on seeded random input and on the real
// ICT face; batches larger than one buffer; device selection. Runs on any
// Vulkan device, lavapipe in CI. Without a device each test skips with the
// reason, unless KEYSMITH_REQUIRE_VULKAN=1, where it fails instead.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <numbers>
#include <optional>
#include <random>
#include <set>
#include <string>

#include "compute/kernels.h"
#include "compute/math/triangle_math.h"
#include "compute/vulkan/chunk_plan.h"
#include "compute/vulkan/vulkan_backend.h"
#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "tests/compute/vulkan_test_support.h"

namespace keysmith {
namespace {

// Tolerances: the GPU runs in float (unit round-off eps = 6e-8), the oracle in
// double, so each bound is a small multiple of eps times the scale of what the
// kernel multiplies or sums, never an absolute number; each is about 10x the
// largest error measured on lavapipe (random input / ICT face), which the tests
// record as properties in their XML output.
//
// J = V' V^-1: float edges carry eps times the mesh's extent, so J_i errs by
// about eps * extent / (shortest edge of i) * |J_i|; relative to that scale.
// Measured 5.5e-7 / 4.7e-8.
constexpr double kGradientTol = 5e-6;
// A^T F at a vertex sums |F| |g| over its rows with cancellation (for a smooth
// field most of it cancels), so relative to the sum of the terms' magnitudes,
// not to the result. Measured 7.9e-8 / 1.5e-7.
constexpr double kRhsTol = 2e-6;
// q(R) and log Y of f = T S^-1, absolute (unit quaternions; log Y entries are
// O(1)). Forming f in float costs about eps * cond(S) * cond(f): the random
// mappings keep both conditions below 4 (the error grows about linearly: at
// cond(f) = 3000 it reaches 5e-5 in q, 3e-4 in log Y). Measured quat 1.4e-7 /
// 9.9e-8, log 6.0e-7 / 5.6e-7.
constexpr double kMappingTol = 5e-6;
// Region sums: float accumulation of thousands of products, strided then by a
// tree, relative to the sum of the products' magnitudes. Measured 8.9e-8 /
// 1.3e-7.
constexpr double kSumTol = 2e-6;
// Blend * J: P quaternion powers, a Jacobi exp and two products in float,
// relative to |Blend_i| |J_i| (a product errs relative to its factors, and
// |Blend| reaches 50 on the real mappings). Measured 9.0e-7 / 1.1e-6.
constexpr double kBlendTol = 1e-5;

// Shared with test_vulkan_chains.cpp (vulkan_test_support.h): sci, the
// backends and REQUIRE_VULKAN_DEVICE, comparisons, random input, ict_face.
using namespace vulkan_test;

// ---- per-kernel checks (shared by the random and the real-data tests) ---------

// Per-triangle scale of J's float error (see kGradientTol): extent / shortest
// edge of the deformed triangle, times |J| and 1.
double gradient_error(const RestFrames& rest, const std::vector<Eigen::MatrixXd>& shapes,
                      const std::vector<Eigen::MatrixXd>& gpu_J, const std::vector<Eigen::MatrixXd>& cpu_J) {
  double worst = 0;
  for (size_t k = 0; k < shapes.size(); ++k) {
    const Eigen::MatrixXd& X = shapes[k];
    const double extent = (X.colwise().maxCoeff() - X.colwise().minCoeff()).norm();
    worst = worse(worst, max_scaled_error(gpu_J[k], cpu_J[k], [&](Eigen::Index i) {
                    double shortest = INFINITY;
                    for (int c = 0; c < 3; ++c)
                      shortest = std::min(shortest, (X.row(rest.F(i, c)) - X.row(rest.F(i, (c + 1) % 3))).norm());
                    const double ratio = shortest > 0 ? extent / shortest : 1.0;
                    return std::max(1.0, ratio * std::max(1.0, cpu_J[k].row(i).cwiseAbs().maxCoeff()));
                  }));
  }
  return worst;
}

// Sum over the rows at vertex v of |F_p|_max |g_corner|_1: the magnitude of the
// terms of (A^T F)(v) (see kRhsTol).
double rhs_error(const RestFrames& target, const TrianglePairs& pairs, const std::vector<Eigen::MatrixXd>& gradients,
                 const std::vector<Eigen::MatrixXd>& gpu_rhs, const std::vector<Eigen::MatrixXd>& cpu_rhs) {
  double worst = 0;
  for (size_t k = 0; k < gradients.size(); ++k)
    worst = worse(worst, max_scaled_error(gpu_rhs[k], cpu_rhs[k], [&](Eigen::Index v) {
                    double s = 0;
                    for (int e = pairs.vertex_rows_offset[v]; e < pairs.vertex_rows_offset[v + 1]; ++e) {
                      const int p = pairs.vertex_rows_row[static_cast<size_t>(e)];
                      const int c = pairs.vertex_rows_corner[static_cast<size_t>(e)];
                      const Eigen::RowVectorXd r = target.Vinv.row(pairs.target[p]);
                      const Eigen::Vector3d r1(r(0), r(1), r(2)), r2(r(3), r(4), r(5));
                      const Eigen::Vector3d g = c == 1 ? r1 : c == 2 ? r2 : Eigen::Vector3d(-(r1 + r2));
                      s += gradients[k].row(pairs.source[p]).cwiseAbs().maxCoeff() * g.cwiseAbs().sum();
                    }
                    return std::max(s, 1e-30);
                  }));
  return worst;
}

void expect_same_decomposition(const MappingDecomposition& gpu_maps, const MappingDecomposition& cpu_maps,
                               double& quat_error, double& log_error) {
  ASSERT_EQ(gpu_maps.examples(), cpu_maps.examples());
  quat_error = log_error = 0;
  for (int e = 0; e < cpu_maps.examples(); ++e) {
    EXPECT_EQ(gpu_maps.flagged[e], cpu_maps.flagged[e]) << "example " << e;
    quat_error = worse(quat_error, max_abs_error(gpu_maps.quat[e], cpu_maps.quat[e]));
    log_error = worse(log_error, max_abs_error(gpu_maps.log_sym[e], cpu_maps.log_sym[e]));
  }
}

// Relative to the sum of the products' magnitudes of each region (kSumTol).
double sums_error(const RegionVertices& regions, const std::vector<Eigen::MatrixXd>& E,
                  const std::vector<Eigen::MatrixXd>& D, const std::vector<RegionSums>& gpu_sums,
                  const std::vector<RegionSums>& cpu_sums) {
  double worst = 0;
  const int P = static_cast<int>(E.size());
  for (size_t k = 0; k < D.size(); ++k)
    for (int r = 0; r < regions.regions(); ++r) {
      for (int m = 0; m <= P; ++m) {
        double scale = 1e-30;
        for (int e = regions.offset[r]; e < regions.offset[r + 1]; ++e) {
          const int v = regions.vertex[static_cast<size_t>(e)];
          scale += (m < P ? E[m].row(v) : D[k].row(v)).cwiseAbs().dot(D[k].row(v).cwiseAbs());
        }
        const double a = m < P ? gpu_sums[k].Btv(r, m) : gpu_sums[k].vtv(r);
        const double b = m < P ? cpu_sums[k].Btv(r, m) : cpu_sums[k].vtv(r);
        worst = worse(worst, std::abs(a - b) / scale);
      }
    }
  return worst;
}

// Relative to |Blend_i| |J_i| (kBlendTol), with |Blend_i| bounded by
// exp(|L_i|_F), L_i = sum_m w_m log Y_m: Rot_i has entries <= 1 and
// |exp(L)|_2 = exp(lambda_max(L)) <= exp(|L|_F).
double blend_error(const MappingDecomposition& maps, const Eigen::VectorXi& triangle_region,
                   const std::vector<Eigen::MatrixXd>& weights, const std::vector<Eigen::MatrixXd>& J,
                   const std::vector<Eigen::MatrixXd>& gpu_out, const std::vector<Eigen::MatrixXd>& cpu_out) {
  double worst = 0;
  for (size_t k = 0; k < J.size(); ++k)
    worst = worse(worst, max_scaled_error(gpu_out[k], cpu_out[k], [&](Eigen::Index i) {
                    tri::Sym6 L = tri::Sym6::Zero();
                    for (int m = 0; m < maps.examples(); ++m)
                      L += weights[k](triangle_region(i), m) * maps.log_sym[m].row(i).transpose();
                    const double blend = std::exp(tri::sym_unpack(L).norm());
                    return std::max(1e-30, blend * J[k].row(i).cwiseAbs().maxCoeff());
                  }));
  return worst;
}

// ---- random input -----------------------------------------------------------

TEST(VulkanKernels, DeformationGradientsMatchCpuOnRandomShapes) {
  REQUIRE_VULKAN_DEVICE();
  const Shapes s = random_shapes(23, 17, 7, 1);
  const RestFrames rest = compute_rest_frames(s.V, s.F);
  ASSERT_EQ(rest.degenerate_count, 1);
  const auto expected = cpu().deformation_gradients(rest, s.X);
  const auto got = gpu().deformation_gradients(rest, s.X);
  const double error = gradient_error(rest, s.X, got, expected);
  RecordProperty("max_scaled_error", sci(error));
  EXPECT_LT(error, kGradientTol);
  EXPECT_TRUE(got[0].row(s.F.rows() - 1).isZero(0)) << "a degenerate rest triangle gives a zero row";
}

TEST(VulkanKernels, GradientRhsMatchesCpuOnRandomPairs) {
  REQUIRE_VULKAN_DEVICE();
  const Shapes s = random_shapes(19, 21, 1, 2);
  const RestFrames target = compute_rest_frames(s.V, s.F);
  // Every valid target triangle takes one or two of 300 random source
  // triangles, as a correspondence between different topologies does (§1).
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> source(0, 299), coin(0, 1);
  std::vector<int> src, tgt;
  for (int i = 0; i < s.F.rows(); ++i)
    for (int copies = 1 + coin(rng); target.valid[static_cast<size_t>(i)] && copies > 0; --copies)
      src.push_back(source(rng)), tgt.push_back(i);
  TrianglePairs pairs;
  pairs.source = Eigen::Map<Eigen::VectorXi>(src.data(), static_cast<Eigen::Index>(src.size()));
  pairs.target = Eigen::Map<Eigen::VectorXi>(tgt.data(), static_cast<Eigen::Index>(tgt.size()));
  index_pair_vertices(pairs, s.F, static_cast<int>(s.V.rows()));
  std::uniform_real_distribution<double> entry(-1.5, 1.5);
  std::vector<Eigen::MatrixXd> gradients;
  for (int k = 0; k < 6; ++k) gradients.push_back(Eigen::MatrixXd::NullaryExpr(300, 9, [&] { return entry(rng); }));

  const auto expected = cpu().gradient_rhs(target, pairs, gradients);
  const auto got = gpu().gradient_rhs(target, pairs, gradients);
  const double error = rhs_error(target, pairs, gradients, got, expected);
  RecordProperty("max_scaled_error", sci(error));
  EXPECT_LT(error, kRhsTol);
}

TEST(VulkanKernels, DecomposeMappingsMatchesCpuOnRandomMappings) {
  REQUIRE_VULKAN_DEVICE();
  std::vector<Eigen::MatrixXd> S, T;
  random_training(5, 2000, 4, S, T);
  const MappingDecomposition expected = cpu().decompose_mappings(S, T);
  const MappingDecomposition got = gpu().decompose_mappings(S, T);
  for (int e = 0; e < 5; ++e) {
    ASSERT_EQ(expected.flagged[e][0] + expected.flagged[e][1] + expected.flagged[e][2], 3) << "the planted cases";
    EXPECT_EQ(std::count(expected.flagged[e].begin(), expected.flagged[e].end(), 1), 3);
  }
  double quat_error, log_error;
  expect_same_decomposition(got, expected, quat_error, log_error);
  RecordProperty("quat_error", sci(quat_error));
  RecordProperty("log_error", sci(log_error));
  EXPECT_LT(quat_error, kMappingTol);
  EXPECT_LT(log_error, kMappingTol);
}

TEST(VulkanKernels, RegionSumsMatchCpuOnRandomRegions) {
  REQUIRE_VULKAN_DEVICE();
  const int n = 3000, R = 7, P = 5;
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> region(0, R - 2);  // region R-1 stays empty
  std::uniform_real_distribution<double> d(-1.0, 1.0);
  std::vector<std::vector<int>> members(R);
  for (int v = 0; v < n; ++v) {
    members[static_cast<size_t>(region(rng))].push_back(v);
    if (v % 3 == 0) members[static_cast<size_t>(region(rng))].push_back(v);  // border vertices
  }
  RegionVertices regions;
  regions.offset.push_back(0);
  for (const auto& m : members) {
    regions.vertex.insert(regions.vertex.end(), m.begin(), m.end());
    regions.offset.push_back(static_cast<int>(regions.vertex.size()));
  }
  std::vector<Eigen::MatrixXd> E, D;
  for (int m = 0; m < P; ++m) E.push_back(Eigen::MatrixXd::NullaryExpr(n, 3, [&] { return d(rng); }));
  for (int k = 0; k < 9; ++k) D.push_back(Eigen::MatrixXd::NullaryExpr(n, 3, [&] { return d(rng); }));
  const auto expected = cpu().region_sums(regions, E, D);
  const auto got = gpu().region_sums(regions, E, D);
  const double error = sums_error(regions, E, D, got, expected);
  RecordProperty("max_scaled_error", sci(error));
  EXPECT_LT(error, kSumTol);
  EXPECT_EQ(got[0].vtv(R - 1), 0.0) << "an empty region sums to zero";
}

TEST(VulkanKernels, BlendGradientsMatchCpuOnRandomMappings) {
  REQUIRE_VULKAN_DEVICE();
  const int m = 3000, P = 5, R = 4, K = 6;
  std::vector<Eigen::MatrixXd> S, T;
  random_training(P, m, 6, S, T);
  // Both backends blend the same (CPU) decomposition, so this checks the
  // blend kernel alone.
  const MappingDecomposition maps = cpu().decompose_mappings(S, T);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> region(0, R - 1);
  const Eigen::VectorXi triangle_region = Eigen::VectorXi::NullaryExpr(m, [&] { return region(rng); });
  const auto weights = random_weights(K, R, P, 8);
  std::vector<Eigen::MatrixXd> J;
  for (int k = 0; k < K; ++k) {
    std::vector<Eigen::Matrix3d> Jk;
    for (int i = 0; i < m; ++i) Jk.push_back(random_mapping(rng, std::numbers::pi));
    J.push_back(pack_rows(Jk));
  }
  const auto expected = cpu().blend_gradients(maps, per_triangle(weights, triangle_region), J);
  const auto got = gpu().blend_gradients(maps, per_triangle(weights, triangle_region), J);
  const double error = blend_error(maps, triangle_region, weights, J, got, expected);
  RecordProperty("max_scaled_error", sci(error));
  EXPECT_LT(error, kBlendTol);
}

TEST(VulkanKernels, EmptyBatchesAndNoExamplesMatchCpu) {
  REQUIRE_VULKAN_DEVICE();
  const Shapes s = random_shapes(5, 4, 2, 14);
  const RestFrames rest = compute_rest_frames(s.V, s.F);
  EXPECT_TRUE(gpu().deformation_gradients(rest, {}).empty());
  EXPECT_EQ(gpu().decompose_mappings({}, {}).examples(), 0);
  // No training examples: Blend = I, so the gradients come back unchanged.
  const auto J = cpu().deformation_gradients(rest, s.X);
  const Eigen::VectorXi triangle_region = Eigen::VectorXi::Zero(s.F.rows());
  const std::vector<Eigen::MatrixXd> no_weights(2, Eigen::MatrixXd(1, 0));
  const auto blended = gpu().blend_gradients(MappingDecomposition{}, per_triangle(no_weights, triangle_region), J);
  for (size_t k = 0; k < J.size(); ++k) EXPECT_LT(max_abs_error(blended[k], J[k]), 1e-6);
  const RegionVertices regions = region_vertices(s.F, triangle_region, 1);
  const std::vector<Eigen::MatrixXd> D{s.X[0] - s.V};
  const auto sums = gpu().region_sums(regions, {}, D), expected = cpu().region_sums(regions, {}, D);
  EXPECT_EQ(sums[0].Btv.cols(), 0);
  EXPECT_NEAR(sums[0].vtv(0), expected[0].vtv(0), kSumTol * expected[0].vtv(0));
}

// An index out of range would make a shader read outside its buffer: the
// backend refuses it before any dispatch.
TEST(VulkanKernels, OutOfRangeIndicesAreRefused) {
  REQUIRE_VULKAN_DEVICE();
  const Shapes s = random_shapes(5, 4, 1, 15);
  RestFrames rest = compute_rest_frames(s.V, s.F);
  const auto J = cpu().deformation_gradients(rest, s.X);
  // Weights for one triangle fewer than there are.
  const std::vector<Eigen::MatrixXd> weights{Eigen::MatrixXd::Zero(s.F.rows() - 1, 0)};
  EXPECT_THROW(gpu().blend_gradients(MappingDecomposition{}, weights, J), std::invalid_argument);
  rest.F(2, 1) = static_cast<int>(s.V.rows());
  EXPECT_THROW(gpu().deformation_gradients(rest, s.X), std::invalid_argument);
  RegionVertices regions{{0, 2}, {0, static_cast<int>(s.V.rows())}};
  EXPECT_THROW(gpu().region_sums(regions, {}, {s.X[0]}), std::invalid_argument);
}

// ---- real input: the ICT-FaceKit face (57 scan-derived expressions) ------------

TEST(VulkanKernelsRealData, EveryKernelMatchesCpuOnIctFace) {
  REQUIRE_VULKAN_DEVICE();
  REQUIRE_ICT_FACE();
  const BlendshapeSet& set = *ict_face();
  const int n = set.vertex_count(), K = set.shape_count(), P = 5;
  ASSERT_GE(K, 2 * P);
  const RestFrames rest = compute_rest_frames(set.neutral.V, set.neutral.F);

  // §0 over all expressions.
  const auto J = cpu().deformation_gradients(rest, set.shapes);
  const double gradient = gradient_error(rest, set.shapes, gpu().deformation_gradients(rest, set.shapes), J);
  RecordProperty("gradient_error", sci(gradient));
  EXPECT_LT(gradient, kGradientTol);

  // §5 right-hand sides (identity correspondence on the target).
  const TrianglePairs pairs = identity_pairs(rest, n);
  const double rhs = rhs_error(rest, pairs, J, gpu().gradient_rhs(rest, pairs, J), cpu().gradient_rhs(rest, pairs, J));
  RecordProperty("rhs_error", sci(rhs));
  EXPECT_LT(rhs, kRhsTol);

  // §2, §4: expression 2m stands in for the transferred s_M, 2m + 1 for the
  // artist's t_M, so f = T S^-1 maps one real expression onto another.
  std::vector<Eigen::MatrixXd> S, T;
  for (int m = 0; m < P; ++m) S.push_back(J[2 * m]), T.push_back(J[2 * m + 1]);
  const MappingDecomposition maps = cpu().decompose_mappings(S, T);
  double quat_error, log_error;
  expect_same_decomposition(gpu().decompose_mappings(S, T), maps, quat_error, log_error);
  RecordProperty("quat_error", sci(quat_error));
  RecordProperty("log_error", sci(log_error));
  EXPECT_LT(quat_error, kMappingTol);
  EXPECT_LT(log_error, kMappingTol);

  // §3 over 18 regions (the paper's count): a 6 x 3 grid of the face's
  // bounding box by triangle centroid.
  const int R = 18;
  const Eigen::RowVector3d lo = set.neutral.V.colwise().minCoeff(), hi = set.neutral.V.colwise().maxCoeff();
  Eigen::VectorXi triangle_region(set.triangle_count());
  for (int i = 0; i < set.triangle_count(); ++i) {
    Eigen::RowVector3d c = Eigen::RowVector3d::Zero();
    for (int k = 0; k < 3; ++k) c += set.neutral.V.row(set.neutral.F(i, k)) / 3.0;
    const int bx = std::min(5, static_cast<int>(6 * (c(0) - lo(0)) / (hi(0) - lo(0))));
    const int by = std::min(2, static_cast<int>(3 * (c(1) - lo(1)) / (hi(1) - lo(1))));
    triangle_region(i) = 3 * bx + by;
  }
  const RegionVertices regions = region_vertices(set.neutral.F, triangle_region, R);
  std::vector<Eigen::MatrixXd> E, D;
  for (int m = 0; m < P; ++m) E.push_back(set.shapes[static_cast<size_t>(2 * m + 1)] - set.neutral.V);
  for (const Eigen::MatrixXd& X : set.shapes) D.push_back(X - set.neutral.V);
  const double sums = sums_error(regions, E, D, gpu().region_sums(regions, E, D), cpu().region_sums(regions, E, D));
  RecordProperty("sums_error", sci(sums));
  EXPECT_LT(sums, kSumTol);

  // §4-5 over all expressions with random weights per region.
  const auto weights = random_weights(K, R, P, 9);
  const double blend = blend_error(maps, triangle_region, weights, J,
                                   gpu().blend_gradients(maps, per_triangle(weights, triangle_region), J),
                                   cpu().blend_gradients(maps, per_triangle(weights, triangle_region), J));
  RecordProperty("blend_error", sci(blend));
  EXPECT_LT(blend, kBlendTol);
}

// ---- batches larger than one buffer -------------------------------------------

// A backend whose buffers are capped at `bytes`.
std::unique_ptr<KernelBackend> small_buffer_backend(size_t bytes) {
  VulkanOptions options;
  options.max_buffer_bytes = bytes;
  return make_vulkan_backend(options);
}

// Chunking only changes which dispatch computes an element, never how, so the
// results must be bitwise those of one chunk.
TEST(VulkanKernelsBatching, ShapesBeyondOneBufferGiveTheSameResults) {
  REQUIRE_VULKAN_DEVICE();
  const auto small = small_buffer_backend(size_t{1} << 20);
  // 3043 triangles: 48 gradient fields take 5.3 MB, 6 chunks of 1 MiB.
  const Shapes s = random_shapes(40, 40, 48, 10);
  const RestFrames rest = compute_rest_frames(s.V, s.F);
  const auto J = gpu().deformation_gradients(rest, s.X);
  const auto J_small = small->deformation_gradients(rest, s.X);
  for (size_t k = 0; k < J.size(); ++k) ASSERT_EQ(J_small[k], J[k]) << "shape " << k;

  const TrianglePairs pairs = identity_pairs(rest, static_cast<int>(s.V.rows()));
  const auto rhs = gpu().gradient_rhs(rest, pairs, J), rhs_small = small->gradient_rhs(rest, pairs, J);
  for (size_t k = 0; k < J.size(); ++k) ASSERT_EQ(rhs_small[k], rhs[k]) << "shape " << k;

  std::vector<Eigen::MatrixXd> S(J.begin(), J.begin() + 24), T(J.begin() + 24, J.end());
  const MappingDecomposition maps = gpu().decompose_mappings(S, T), maps_small = small->decompose_mappings(S, T);
  for (int e = 0; e < 24; ++e) {
    ASSERT_EQ(maps_small.quat[e], maps.quat[e]) << "example " << e;
    ASSERT_EQ(maps_small.log_sym[e], maps.log_sym[e]) << "example " << e;
    ASSERT_EQ(maps_small.flagged[e], maps.flagged[e]) << "example " << e;
  }

  Eigen::VectorXi triangle_region = Eigen::VectorXi::Zero(s.F.rows());
  triangle_region.tail(s.F.rows() / 2).setOnes();
  const MappingDecomposition five{{maps.quat.begin(), maps.quat.begin() + 5},
                                  {maps.log_sym.begin(), maps.log_sym.begin() + 5},
                                  {maps.flagged.begin(), maps.flagged.begin() + 5}};
  const auto weights = random_weights(48, 2, 5, 11);
  const auto blended = gpu().blend_gradients(five, per_triangle(weights, triangle_region), J);
  const auto blended_small = small->blend_gradients(five, per_triangle(weights, triangle_region), J);
  for (size_t k = 0; k < J.size(); ++k) ASSERT_EQ(blended_small[k], blended[k]) << "shape " << k;

  const RegionVertices regions = region_vertices(s.F, triangle_region, 2);
  std::vector<Eigen::MatrixXd> D;
  for (const Eigen::MatrixXd& X : s.X) D.push_back(X - s.V);
  const std::vector<Eigen::MatrixXd> E(D.begin(), D.begin() + 5);
  std::vector<Eigen::MatrixXd> many;  // 192 fields of 1600 vertices: 3.7 MB
  for (int copy = 0; copy < 4; ++copy) many.insert(many.end(), D.begin(), D.end());
  const auto sums = gpu().region_sums(regions, E, many), sums_small = small->region_sums(regions, E, many);
  for (size_t k = 0; k < many.size(); ++k) {
    ASSERT_EQ(sums_small[k].Btv, sums[k].Btv) << "shape " << k;
    ASSERT_EQ(sums_small[k].vtv, sums[k].vtv) << "shape " << k;
  }
}

// Where one shape's triangles exceed a buffer, the per-triangle kernels split
// the triangles too; the gathering kernels cannot and say why.
TEST(VulkanKernelsBatching, TrianglesBeyondOneBufferGiveTheSameResults) {
  REQUIRE_VULKAN_DEVICE();
  const auto tiny = small_buffer_backend(16 << 10);
  const Shapes s = random_shapes(30, 30, 3, 12);  // 1683 triangles: 60.6 kB of J per shape
  const RestFrames rest = compute_rest_frames(s.V, s.F);
  const auto J = gpu().deformation_gradients(rest, s.X);
  const auto J_tiny = tiny->deformation_gradients(rest, s.X);
  for (size_t k = 0; k < J.size(); ++k) ASSERT_EQ(J_tiny[k], J[k]) << "shape " << k;

  const std::vector<Eigen::MatrixXd> S{J[0], J[1]}, T{J[1], J[2]};
  const MappingDecomposition maps = gpu().decompose_mappings(S, T), maps_tiny = tiny->decompose_mappings(S, T);
  for (int e = 0; e < 2; ++e) {
    ASSERT_EQ(maps_tiny.quat[e], maps.quat[e]);
    ASSERT_EQ(maps_tiny.log_sym[e], maps.log_sym[e]);
  }
  const Eigen::VectorXi triangle_region = Eigen::VectorXi::Zero(s.F.rows());
  const auto weights = random_weights(3, 1, 2, 13);
  ASSERT_EQ(tiny->blend_gradients(maps, per_triangle(weights, triangle_region), J)[2],
            gpu().blend_gradients(maps, per_triangle(weights, triangle_region), J)[2]);

  const TrianglePairs pairs = identity_pairs(rest, static_cast<int>(s.V.rows()));
  try {
    tiny->gradient_rhs(rest, pairs, J);
    ADD_FAILURE() << "gradient_rhs of 60 kB per shape fit a 16 kB buffer";
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("gradient_rhs"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("16384 bytes per storage buffer"), std::string::npos) << e.what();
  }
}

TEST(VulkanChunkPlan, FillsBuffersAndSplitsTrianglesOnlyWhenOneShapeDoesNotFit) {
  using vk::BufferSize;
  const vk::ChunkLimits limits{1000, 100000, 1 << 20, 65535};
  // 10 bytes per item shared, 4 per item per shape: 50 items x 5 shapes fit.
  const std::vector<BufferSize> buffers{{0, 10, false}, {0, 4, true}};
  const vk::ChunkPlan all = vk::plan_chunks(buffers, 50, 12, limits, true);
  EXPECT_EQ(all.items, 50u);
  EXPECT_EQ(all.shapes, 5u);
  // 400 items: the shared buffer (4000 bytes) does not fit; 100 items do,
  // with 1000 / 400 = 2 shapes.
  const vk::ChunkPlan split = vk::plan_chunks(buffers, 400, 12, limits, true);
  EXPECT_EQ(split.items, 100u);
  EXPECT_EQ(split.shapes, 2u);
  EXPECT_THROW(vk::plan_chunks(buffers, 400, 12, limits, false), DeviceError);
  EXPECT_EQ(vk::plan_chunks({{0, 4, true}}, 10, 100, {1000, 120, 1 << 20, 65535}, true).shapes, 3u)
      << "the memory budget binds: 120 bytes for chunks of 40";
}

// ---- device selection -----------------------------------------------------------

TEST(VulkanDevice, ABadSelectionListsTheDevicesSeen) {
  REQUIRE_VULKAN_DEVICE();
  // "vulkan (<name>)": the default device must be named in the refusal.
  const std::string name = gpu().name();
  const std::string device = name.substr(8, name.size() - 9);
  for (const std::string bad : {"no-such-device-7f3a", "999"}) {
    VulkanOptions options;
    options.device = bad;
    try {
      make_vulkan_backend(options);
      ADD_FAILURE() << "device '" << bad << "' was accepted";
    } catch (const DeviceError& e) {
      const std::string message = e.what();
      EXPECT_NE(message.find("devices seen"), std::string::npos) << message;
      EXPECT_NE(message.find(device), std::string::npos) << message;
      EXPECT_NE(message.find("'" + bad + "'"), std::string::npos) << message;
    }
  }
}

TEST(VulkanDevice, SelectsByCaseInsensitiveNameAndByEnvironment) {
  REQUIRE_VULKAN_DEVICE();
  const std::string name = gpu().name();
  std::string upper = name.substr(8, name.size() - 9);
  std::transform(upper.begin(), upper.end(), upper.begin(), [](unsigned char c) { return std::toupper(c); });
  VulkanOptions options;
  options.device = upper;
  EXPECT_EQ(make_vulkan_backend(options)->name(), name);

  const char* saved = std::getenv("KEYSMITH_DEVICE");
  const std::string saved_value = saved ? saved : "";
  setenv("KEYSMITH_DEVICE", "no-such-device-7f3a", 1);
  try {
    make_vulkan_backend();
    ADD_FAILURE() << "$KEYSMITH_DEVICE was ignored";
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("$KEYSMITH_DEVICE"), std::string::npos) << e.what();
  }
  if (saved)
    setenv("KEYSMITH_DEVICE", saved_value.c_str(), 1);
  else
    unsetenv("KEYSMITH_DEVICE");
}

}  // namespace
}  // namespace keysmith
