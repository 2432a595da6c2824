// The whole method on real characters from data/ (ICT-FaceKit): two
// identities of one topology, the full head with its separate parts.
#include <gtest/gtest.h>

#include <filesystem>

#include "compute/kernels.h"
#include "host/analysis/evaluate.h"
#include "host/io/blendshape_io.h"
#include "host/method/pipeline.h"
#include "tests/support/test_data.h"
#include "tests/support/test_support.h"

namespace ks = keysmith;

namespace {

const std::string kData = std::string(KEYSMITH_DATA_DIR);
const std::vector<std::string> kExamples = {"jawOpen", "eyeBlink_L", "mouthSmile_L", "mouthPucker", "browInnerUp_L"};
const std::vector<std::string> kHeldOut = {"eyeBlink_R", "mouthSmile_R", "jawLeft",      "mouthFunnel",
                                           "browDown_L", "mouthClose",   "cheekSquint_L"};

#define REQUIRE_DATA() REQUIRE_TEST_DATA(std::filesystem::exists(kData + "/ict/ict.glb"))

const ks::ShapeResult& find(const ks::JobResult& r, const std::string& name) {
  for (const auto& s : r.shapes)
    if (s.name == name) return s;
  throw std::runtime_error("no result " + name);
}

}  // namespace

TEST(RealData, IctIdentityToFullHead) {
  REQUIRE_DATA();
  const std::string source_path = kData + "/ict/ict_identity000.glb", target_path = kData + "/ict/ict.glb";
  const ks::BlendshapeSet source = ks::read_gltf(source_path);
  const ks::BlendshapeSet reference = ks::read_gltf(target_path);
  const auto names = ks::match_names(source.names, reference.names, std::nullopt);
  auto backend = ks::make_reference_backend();
  ks::JobOptions options;
  options.only = kExamples;
  options.only.insert(options.only.end(), kHeldOut.begin(), kHeldOut.end());
  options.examples = kExamples;
  options.correction = ks::Correction::mapping;  // the chain, on a full head: its examples come back

  const ks::JobResult plain =
      ks::run_transfer(source, source_path, reference, target_path, names, nullptr, *backend, options);
  const ks::Regions one_region = ks::single_region(reference.triangle_count());
  const ks::JobResult styled =
      ks::run_retarget(source, source_path, reference, target_path, names, &one_region, nullptr, *backend, options);
  ASSERT_EQ(plain.failed_count(), 0);
  ASSERT_EQ(styled.failed_count(), 0);
  // The artist's five, then one mirrored example per one-sided example whose
  // opposite side has none (the weights' columns, in blend order).
  ASSERT_EQ(styled.example_names.size(), kExamples.size() + styled.mirrored.size());
  for (const auto& shape : styled.shapes)
    if (!shape.mirrored_from.empty()) {
      const std::pair<std::string, std::string> made{shape.mirrored_from, shape.name};
      EXPECT_NE(std::find(styled.mirrored.begin(), styled.mirrored.end(), made), styled.mirrored.end()) << shape.name;
    }

  // The five examples come back: written as the artist made them, and the
  // chain f_M(s_M) -> t_M reproduces them to solver precision.
  for (const std::string& name : kExamples) {
    const auto& shape = find(styled, name);
    EXPECT_TRUE(shape.training);
    EXPECT_LT(shape.training_error, 1e-6) << name;
    EXPECT_EQ(shape.X, reference.shapes[static_cast<size_t>(reference.find(name))]) << name;
  }

  // Held-out error of both commands against ICT's own shapes, reported.
  ks::EvaluateOptions eval;
  eval.exclude = kExamples;
  const auto score = [&](const ks::JobResult& r) {
    return ks::evaluate(ks::result_set(reference, r), "result", reference, target_path, std::nullopt, eval);
  };
  const ks::Evaluation e_plain = score(plain), e_styled = score(styled);
  ASSERT_EQ(e_plain.scored_count(), static_cast<int>(kHeldOut.size()));
  ks::BlendshapeSet still = reference;  // "no motion": every shape left at the neutral
  for (auto& X : still.shapes) X = reference.neutral.V;
  const double no_motion = ks::evaluate(still, "neutral", reference, target_path, std::nullopt, eval).mean_of_means();
  keysmith::testing::record("measured", "ICT identity000 -> ict.glb, held-out mean error (% of diagonal): transfer ",
                            e_plain.mean_of_means(), ", retarget ", e_styled.mean_of_means(), ", no motion ",
                            no_motion);
  RecordProperty("transfer_percent", std::to_string(e_plain.mean_of_means()));
  RecordProperty("retarget_percent", std::to_string(e_styled.mean_of_means()));
  // Both land far closer to the artist's shapes than doing nothing.
  EXPECT_LT(e_plain.mean_of_means(), 0.25 * no_motion);
  EXPECT_LT(e_styled.mean_of_means(), 0.25 * no_motion);

  // Separate parts (eyes, teeth, lashes) keep their place: on jawLeft, which
  // moves no eye, the eyeballs (vertices 21451..24590) stay where they are.
  const Eigen::MatrixXd moved = find(plain, "jawLeft").X - reference.neutral.V;
  const double diag = ks::bounding_box_diagonal(reference.neutral.V);
  EXPECT_LT(moved.middleRows(21451, 24590 - 21451 + 1).rowwise().norm().maxCoeff(), 1e-4 * diag);
}
