// `--mirror blend` on a real pair: MakeHuman head -> ICT face with the five
// examples `keysmith suggest` picks (mouthLeft, jawOpen, jawLeft,
// mouthSmileLeft, noseSneerRight), whose mirror images (mouthRight, jawRight,
// ...) join every region's weight fit. An example and its mirror image move
// mid-face regions nearly opposite ways; coupled, the fit added the two where
// their displacements cancel and their corrections do not, and a held-out
// shape had a vertex 15.4% of the diagonal off (cheekPuff; EVALUATION.md).
#include <gtest/gtest.h>

#include "compute/kernels.h"
#include "host/analysis/evaluate.h"
#include "host/method/pipeline.h"
#include "tests/support/shared_pairs.h"
#include "tests/support/test_data.h"
#include "tests/support/test_support.h"

namespace ks = keysmith;

TEST(MirrorRealData, BlendOfAnExampleAndItsMirrorImageMakesNoSpike) {
  REQUIRE_TEST_DATA(ks::testing::has_shared_data());
  const ks::testing::MakeHumanToIctFace pair;
  const ks::CorrespondenceSolve solved = pair.default_correspondence();
  const auto names = pair.matched_names();
  auto backend = ks::make_reference_backend();
  ks::JobOptions options;
  options.examples = {"mouthLeft", "jawOpen", "jawLeft", "mouthSmileLeft", "noseSneerRight"};
  options.correction = ks::Correction::mapping;  // the mirrored examples join the mappings' blend
  options.mirror = ks::MirrorUse::blend;
  const ks::JobResult result = ks::run_retarget(pair.source, pair.source_path, pair.target, pair.target_path, names,
                                                nullptr, &solved.correspondence, *backend, options);
  ASSERT_EQ(result.failed_count(), 0);
  ASSERT_EQ(result.mirrored.size(), 4u);  // jawRight, mouthRight, mouthSmile_R, noseSneer_L

  ks::EvaluateOptions eval;
  eval.exclude = {"mouthLeft", "jawOpen", "jawLeft", "mouthSmile_L", "noseSneer_R"};
  for (const auto& [example, mirrored] : result.mirrored) eval.exclude.push_back(mirrored);
  const ks::Evaluation e =
      ks::evaluate(ks::result_set(pair.target, result), "result", pair.target, pair.target_path, pair.pairs, eval);
  EXPECT_EQ(e.scored_count(), 42);
  keysmith::testing::record("measured", "suggested five, --mirror blend: held-out mean ", e.mean_of_means(),
                            "%, worst vertex ", e.worst_vertex(), "% (", e.worst_shape(), ")");
  // Uncoupled: 7.43% (mouthClose; plain transfer 7.20%); coupled: 15.42% (cheekPuff).
  EXPECT_LT(e.worst_vertex(), 9.0);
  EXPECT_LT(e.mean_of_means(), 0.50);  // uncoupled 0.4776, coupled 0.5447
}
