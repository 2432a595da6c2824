// Same content, same result (docs/method.md, "Invariances"): a retarget of
// MakeHuman head -> ICT face depends on the geometry only, not on the order
// of either file's shape keys, the target's shape names, where either
// character stands (any rotation, translation and uniform scale, with markers
// or, on a same-topology pair, without), the thread count, the batch size or
// the shard. Each result is compared shape by shape (by source name) with the
// untouched run, mapped back through the similarity where one was applied:
// within 1e-6 of the target's diagonal on the double `reference` backend and
// within the float backends' parity bound, 1e-5, on `cpu` (the Vulkan
// backend's too where a Vulkan device is). The same-topology case runs on
// the bundled example; the others on data/.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <limits>
#include <map>
#include <numeric>
#include <random>
#include <string>

#include "compute/kernels.h"
#include "compute/math/parallel_for.h"
#include "host/io/blendshape_io.h"
#include "host/method/correspondence/correspondence.h"
#include "host/method/pipeline.h"
#include "tests/compute/vulkan_test_support.h"
#include "tests/support/invariance_support.h"
#include "tests/support/shared_pairs.h"
#include "tests/support/test_data.h"

namespace ks = keysmith;
using ks::testing::Similarity;

namespace {

constexpr double kReferenceBar = 1e-6;  // double backend: rounding only
constexpr double kFloatBar = 1e-5;      // float backends' parity bound against the reference
// Threads, batches and shards change no operation: the results are the same bits.
constexpr double kExact = std::numeric_limits<double>::min();

// The gap below the bar, and the shape where it is largest when it is not.
#define EXPECT_GAP_BELOW(gap_expression, bar) \
  if (const auto gap = (gap_expression); true) EXPECT_LT(gap.value, bar) << gap << ": "

// The five examples (source names).
const std::vector<std::string> kExamples = {"jawOpen", "eyeBlinkLeft", "mouthSmileLeft", "mouthPucker", "browInnerUp"};

struct Variant {
  ks::BlendshapeSet source, target;
  std::vector<ks::Marker> markers;
  std::vector<ks::NamePair> pairs;
};

class InvarianceRealData : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!ks::testing::has_shared_data()) return;
    pair_ = new ks::testing::MakeHumanToIctFace();
  }
  static void TearDownTestSuite() {
    delete pair_;
    pair_ = nullptr;
  }
  void SetUp() override { REQUIRE_TEST_DATA(pair_); }

  static Variant untouched() { return {pair_->source, pair_->target, pair_->markers, pair_->pairs}; }

  static ks::JobResult retarget(const Variant& v, ks::KernelBackend& backend, const ks::JobOptions& options) {
    const ks::CorrespondenceSolve solved =
        ks::solve_correspondence(v.source.neutral, v.target.neutral, v.markers, "markers");
    const auto names = ks::match_names(v.source.names, v.target.names, v.pairs, "pairs");
    ks::JobOptions o = options;
    o.examples = kExamples;
    return ks::run_retarget(v.source, "source", v.target, "target", names, nullptr, &solved.correspondence, backend, o);
  }

  static double diagonal() { return ks::bounding_box_diagonal(pair_->target.neutral.V); }

  static inline ks::testing::MakeHumanToIctFace* pair_ = nullptr;
};

// The per-triangle mappings (--correction mapping) with a pose-space share.
ks::JobOptions mapping(double share = ks::kPoseSpaceShare) {
  ks::JobOptions o;
  o.correction = ks::Correction::mapping;
  o.pose_space_share = share;
  return o;
}

ks::JobOptions without_mirror() {
  ks::JobOptions o = mapping();
  o.mirror = ks::MirrorUse::off;
  return o;
}

std::string label(const ks::JobOptions& o) {
  return std::string(ks::to_string(o.correction)) + ", pose-space " + std::to_string(o.pose_space_share) + ", mirror " +
         (o.mirror == ks::MirrorUse::off ? "off" : "own");
}

TEST_F(InvarianceRealData, AnyOrderOfTheTargetsShapeKeysGivesTheSameResult) {
  auto backend = ks::make_reference_backend();
  std::mt19937 random(29);
  for (const ks::JobOptions& options : {ks::JobOptions{}, mapping(), mapping(0), without_mirror()}) {
    const ks::JobResult base = retarget(untouched(), *backend, options);
    Variant v = untouched();
    v.target = ks::testing::shuffled(v.target, random);
    const ks::JobResult moved = retarget(v, *backend, options);
    EXPECT_GAP_BELOW(ks::testing::max_gap(base, moved, {}, diagonal()), kReferenceBar) << label(options);
  }
}

TEST_F(InvarianceRealData, RenamedExamplesAndAnyOrderOfTheSourceGiveTheSameResult) {
  auto backend = ks::make_reference_backend();
  const ks::JobResult base = retarget(untouched(), *backend, {});
  std::mt19937 random(30);
  Variant v = untouched();
  v.source = ks::testing::shuffled(v.source, random);
  ks::testing::rename_target_shapes(v.target, v.pairs, "sculpt_");
  const ks::JobResult moved = retarget(v, *backend, {});
  EXPECT_GAP_BELOW(ks::testing::max_gap(base, moved, {}, diagonal()), kReferenceBar);
}

TEST_F(InvarianceRealData, TheTargetUnderASimilarityGivesTheSameResultInItsOwnFrame) {
  auto backend = ks::make_reference_backend();
  std::mt19937 random(31);
  const std::vector<Similarity> motions = {Similarity::moved({0.3, 1.6, 0.2}), Similarity::scaled(0.01),
                                           Similarity::turned(30.0), Similarity::random(random)};
  for (const ks::JobOptions& options : {ks::JobOptions{}, mapping(), mapping(0), without_mirror()}) {
    const ks::JobResult base = retarget(untouched(), *backend, options);
    for (const Similarity& motion : motions) {
      Variant v = untouched();
      v.target = motion.apply(v.target);
      const ks::JobResult moved = retarget(v, *backend, options);
      EXPECT_GAP_BELOW(ks::testing::max_gap(base, moved, motion, diagonal()), kReferenceBar)
          << motion.label << ", " << label(options);
    }
  }
}

TEST_F(InvarianceRealData, TheSourceUnderASimilarityGivesTheSameResult) {
  auto backend = ks::make_reference_backend();
  std::mt19937 random(32);
  const ks::JobResult base = retarget(untouched(), *backend, {});
  const Similarity motion = Similarity::random(random);
  Variant v = untouched();
  v.source = motion.apply(v.source);
  const ks::JobResult moved = retarget(v, *backend, {});
  EXPECT_GAP_BELOW(ks::testing::max_gap(base, moved, {}, diagonal()), kReferenceBar) << motion.label;
}

TEST_F(InvarianceRealData, FloatBackendAgreesUnderReorderingAndASimilarity) {
  auto backend = ks::make_cpu_backend();
  std::mt19937 random(33);
  for (const ks::JobOptions& options : {ks::JobOptions{}, mapping(), mapping(0)}) {
    const ks::JobResult base = retarget(untouched(), *backend, options);
    Variant v = untouched();
    v.target = ks::testing::shuffled(v.target, random);
    const Similarity motion = Similarity::random(random);
    v.target = motion.apply(v.target);
    const ks::JobResult moved = retarget(v, *backend, options);
    EXPECT_GAP_BELOW(ks::testing::max_gap(base, moved, motion, diagonal()), kFloatBar)
        << label(options) << ", " << motion.label;
  }
}

TEST_F(InvarianceRealData, VulkanBackendAgreesUnderReorderingAndASimilarity) {
  using namespace ks::vulkan_test;
  REQUIRE_VULKAN_DEVICE();
  std::mt19937 random(34);
  for (const ks::JobOptions& options : {ks::JobOptions{}, mapping()}) {
    const ks::JobResult base = retarget(untouched(), gpu(), options);
    Variant v = untouched();
    v.target = ks::testing::shuffled(v.target, random);
    const Similarity motion = Similarity::random(random);
    v.target = motion.apply(v.target);
    EXPECT_GAP_BELOW(ks::testing::max_gap(base, retarget(v, gpu(), options), motion, diagonal()), kFloatBar)
        << label(options) << ", " << motion.label;
  }
}

TEST_F(InvarianceRealData, ThreadsBatchSizesAndShardsDoNotChangeTheResult) {
  auto backend = ks::make_cpu_backend();
  const ks::JobResult base = retarget(untouched(), *backend, mapping());
  ks::ThreadPool& pool = ks::ThreadPool::instance();
  pool.set_threads(1);
  const ks::JobResult one_thread = retarget(untouched(), *backend, mapping());
  pool.set_threads(0);
  EXPECT_GAP_BELOW(ks::testing::max_gap(base, one_thread, {}, diagonal()), kExact) << "1 thread";
  for (const int batch : {1, 7, 32}) {
    ks::JobOptions o = mapping();
    o.batch_size = batch;
    EXPECT_GAP_BELOW(ks::testing::max_gap(base, retarget(untouched(), *backend, o), {}, diagonal()), kExact)
        << "batch " << batch;
  }
  // Three shards of the selection, put together, are the whole.
  const int total = base.shape_count;
  ks::JobResult joined;
  for (int s = 0; s < 3; ++s) {
    ks::JobOptions o = mapping();
    o.first_shape = s * total / 3;
    o.end_shape = (s + 1) * total / 3;
    ks::JobResult part = retarget(untouched(), *backend, o);
    for (ks::ShapeResult& shape : part.shapes) joined.shapes.push_back(std::move(shape));
  }
  EXPECT_GAP_BELOW(ks::testing::max_gap(base, joined, {}, diagonal()), kExact) << "sharded";
}

// Without markers: a same-topology pair (the bundled example, two ICT
// identities) is aligned by the similarity of all its vertices, so the
// target or the source under any similarity, and the target's shape keys in
// any order, give the same result.
TEST(InvarianceSameTopology, TheBundledExampleUnderASimilarityGivesTheSameResult) {
  const std::string folder = std::string(KEYSMITH_SOURCE_DIR) + "/examples/ict_face/";
  const ks::BlendshapeSet source = ks::read_gltf(folder + "source.glb"), target = ks::read_gltf(folder + "target.glb");
  auto backend = ks::make_reference_backend();
  const auto run = [&](const ks::BlendshapeSet& s, const ks::BlendshapeSet& t) {
    return ks::run_retarget(s, "source", t, "target", ks::match_names(s.names, t.names, {}, ""), nullptr, nullptr,
                            *backend, {});
  };
  const double diagonal = ks::bounding_box_diagonal(target.neutral.V);
  const ks::JobResult base = run(source, target);
  ASSERT_EQ(base.failed_count(), 0);
  std::mt19937 random(35);
  const Similarity motion = Similarity::random(random);
  EXPECT_GAP_BELOW(
      ks::testing::max_gap(base, run(source, motion.apply(ks::testing::shuffled(target, random))), motion, diagonal),
      kReferenceBar)
      << "target: " << motion.label;
  const Similarity source_motion = Similarity::random(random);
  EXPECT_GAP_BELOW(ks::testing::max_gap(base, run(source_motion.apply(source), target), {}, diagonal), kReferenceBar)
      << "source: " << source_motion.label;
}

}  // namespace
