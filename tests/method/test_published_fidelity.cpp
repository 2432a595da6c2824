// The headline rows of EVALUATION.md ("The issue's five", MakeHuman head ->
// ICT face) are still what the code gives: plain transfer and the default
// retarget, scored on both halves of scripts/fidelity_split.tsv with the
// training examples and the shapes mirroring makes left out, by the honest
// measures (where the reference moves, the relative L2 error over all
// vertices, the drift of the still vertices, the worst vertex, the shapes
// with vertices more than 3% off) and the secondary mean over moving
// vertices. A change that moves any of these figures by more than 0.1%
// changes the published table: rerun `bash scripts/fidelity.sh` and update
// EVALUATION.md and the figures here together. The bar the default meets on
// the test half (no held-out shape more than 10% worse than plain transfer
// where the reference moves or by its relative L2 error) is checked as a
// fact of its own.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "compute/kernels.h"
#include "host/analysis/evaluate.h"
#include "host/method/pipeline.h"
#include "tests/support/shared_pairs.h"
#include "tests/support/test_data.h"

namespace ks = keysmith;

namespace {

// The target shapes of one half of the fixed split ("validation" or "test").
std::vector<std::string> split_half(const std::string& half) {
  std::ifstream in(std::string(KEYSMITH_SOURCE_DIR) + "/scripts/fidelity_split.tsv");
  std::vector<std::string> targets;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    std::string which, source, target;
    std::getline(fields, which, '\t');
    std::getline(fields, source, '\t');
    std::getline(fields, target, '\t');
    if (which != half) continue;
    std::istringstream parts(target);  // "A+B" names both parts
    for (std::string part; std::getline(parts, part, '+');) targets.push_back(part);
  }
  return targets;
}

struct Figures {
  double reference_moving, relative_l2, drift, worst;
  int far_shapes;
  double mean;  // over moving vertices (secondary)
};

void expect_figures(const ks::Evaluation& e, const Figures& published, const std::string& label) {
  // 0.1%: far above the float backends' 1e-6 and the tables' rounding, far
  // below any change of method.
  const auto expect_close = [&](double measured, double value, const char* what) {
    EXPECT_NEAR(measured / value, 1.0, 1e-3) << label << ": " << what << " " << measured << ", published " << value;
  };
  expect_close(e.mean_of_reference_moving_means(), published.reference_moving, "mean where the reference moves");
  expect_close(e.pooled_relative_l2(), published.relative_l2, "relative L2 error");
  expect_close(e.mean_drift(), published.drift, "drift");
  expect_close(e.worst_vertex(), published.worst, "worst vertex");
  EXPECT_EQ(e.far_shape_count(), published.far_shapes) << label << ": shapes with vertices more than 3% off";
  expect_close(e.mean_of_means(), published.mean, "mean over moving vertices");
}

}  // namespace

TEST(FidelityRealData, TheIssueSetOnMakeHumanToIctFaceIsAsEvaluationMdSays) {
  REQUIRE_TEST_DATA(ks::testing::has_shared_data());
  const ks::testing::MakeHumanToIctFace pair;
  const ks::CorrespondenceSolve solved = pair.default_correspondence();
  const auto names = pair.matched_names();
  auto backend = ks::make_reference_backend();
  ks::JobOptions options;
  const ks::JobResult transfer = ks::run_transfer(pair.source, pair.source_path, pair.target, pair.target_path, names,
                                                  &solved.correspondence, *backend, options);
  options.examples = {"jawOpen", "eyeBlinkLeft", "mouthSmileLeft", "mouthPucker", "browInnerUp"};
  const ks::JobResult retarget = ks::run_retarget(pair.source, pair.source_path, pair.target, pair.target_path, names,
                                                  nullptr, &solved.correspondence, *backend, options);
  ASSERT_EQ(transfer.failed_count(), 0);
  ASSERT_EQ(retarget.failed_count(), 0);

  std::vector<std::string> left_out = {"jawOpen",     "eyeBlink_L",    "mouthSmile_L",
                                       "mouthPucker", "browInnerUp_L", "browInnerUp_R"};
  for (const auto& [example, mirrored] : retarget.mirrored) left_out.push_back(mirrored);
  ASSERT_EQ(left_out.size(), 8u);  // eyeBlink_R and mouthSmile_R are mirrored

  // half -> (plain transfer, default retarget), EVALUATION.md's table.
  const std::vector<std::pair<std::string, std::pair<Figures, Figures>>> published = {
      {"validation", {{0.7297, 55.558, 0.04977, 7.1885, 4, 0.6136}, {0.7175, 52.892, 0.04971, 6.0025, 5, 0.6065}}},
      {"test", {{0.6549, 68.659, 0.02990, 5.4451, 5, 0.6052}, {0.6465, 67.064, 0.02967, 5.5489, 6, 0.5957}}},
  };
  for (const auto& [half, figures] : published) {
    ks::EvaluateOptions eval;
    eval.exclude = left_out;
    for (const std::string& shape : split_half(half == "test" ? "validation" : "test")) eval.exclude.push_back(shape);
    const ks::Evaluation plain = ks::evaluate(ks::result_set(pair.target, transfer), "transfer", pair.target,
                                              pair.target_path, pair.pairs, eval);
    const ks::Evaluation result = ks::evaluate(ks::result_set(pair.target, retarget), "retarget", pair.target,
                                               pair.target_path, pair.pairs, eval);
    EXPECT_EQ(plain.scored_count(), 22) << half;
    expect_figures(plain, figures.first, half + ", plain transfer");
    expect_figures(result, figures.second, half + ", retarget");

    // No shape of the test half more than 10% worse than plain transfer
    // where the reference moves or by its relative L2 error.
    if (half != "test") continue;
    ASSERT_EQ(plain.shapes.size(), result.shapes.size());
    for (size_t k = 0; k < result.shapes.size(); ++k) {
      const ks::ShapeScore &r = result.shapes[k], &p = plain.shapes[k];
      ASSERT_EQ(r.name, p.name);
      if (r.combination) continue;
      EXPECT_LE(r.relative_l2, 1.1 * p.relative_l2) << half << ": " << r.name;
      EXPECT_LE(r.reference_moving_mean, 1.1 * p.reference_moving_mean) << half << ": " << r.name;
    }
  }
}
