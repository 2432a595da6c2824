// keysmith suggest: the greedy ranking of expressions to sculpt first. On a
// set built from known independent motions, the picks span the set exactly
// once they cover every motion, and mirroring lets one pick cover both sides.
#include <gtest/gtest.h>

#include <set>

#include "host/analysis/suggest.h"
#include "host/core/errors.h"
#include "tests/support/synthetic_face.h"

namespace ks = keysmith;
using ks::testing::bump;

namespace {

// Five independent motions (a brow and a smile on each side, a jaw) and two
// expressions mixing them with weights in [0, 1].
ks::BlendshapeSet motions_set() {
  ks::BlendshapeSet s;
  s.neutral = ks::testing::dome_grid(21);
  const Eigen::MatrixXd& V = s.neutral.V;
  const Eigen::MatrixXd browL = bump(V, 0.45, 0.55, 0.25, {0.0, 0.1, 0.02});
  const Eigen::MatrixXd browR = bump(V, -0.45, 0.55, 0.25, {0.0, 0.1, 0.02});
  const Eigen::MatrixXd smileL = bump(V, 0.4, -0.4, 0.25, {0.08, 0.05, 0.0});
  const Eigen::MatrixXd smileR = bump(V, -0.4, -0.4, 0.25, {-0.08, 0.05, 0.0});
  const Eigen::MatrixXd jaw = bump(V, 0.0, -0.7, 0.35, {0.0, -0.12, 0.03});
  auto add = [&](const std::string& name, const Eigen::MatrixXd& D) {
    s.names.push_back(name);
    s.shapes.push_back(V + D);
  };
  add("browUpLeft", browL);
  add("browUpRight", browR);
  add("smileLeft", smileL);
  add("smileRight", smileR);
  add("jawOpen", jaw);
  add("surprise", 0.6 * browL + 0.6 * browR + 0.8 * jaw);
  add("grin", smileL + smileR + 0.3 * jaw);
  add("still", Eigen::MatrixXd::Zero(V.rows(), 3));  // moves nothing: never a pick
  return s;
}

}  // namespace

TEST(Suggest, PicksSpanTheSetOnceEveryMotionIsCovered) {
  const ks::BlendshapeSet s = motions_set();
  const ks::Regions one = ks::single_region(s.triangle_count());
  ks::SuggestOptions options;
  options.count = 3;  // with mirroring, three picks can cover all five motions
  const auto ranking = ks::suggest_examples(s, "set.glb", one, options);
  ASSERT_EQ(ranking.size(), 3u);
  std::set<std::string> covered;
  for (size_t k = 0; k < ranking.size(); ++k) {
    covered.insert(ranking[k].name);
    if (!ranking[k].mirrored.empty()) covered.insert(ranking[k].mirrored);
    if (k > 0) EXPECT_LE(ranking[k].unexplained, ranking[k - 1].unexplained + 1e-12);
    EXPECT_NE(ranking[k].name, "still");
  }
  EXPECT_EQ(covered, (std::set<std::string>{"browUpLeft", "browUpRight", "smileLeft", "smileRight", "jawOpen"}));
  // The mixes lie inside the bounded span of the motions (weights in [0, 1]):
  // nothing is left unexplained but the ridge's trace.
  EXPECT_LT(ranking.back().unexplained, 1e-3);
  EXPECT_GT(ranking.front().unexplained, 0.05);
}

TEST(Suggest, WithoutMirroringThreePicksCannotCoverFiveMotions) {
  const ks::BlendshapeSet s = motions_set();
  ks::SuggestOptions options;
  options.count = 3;
  options.mirror = false;
  const auto ranking = ks::suggest_examples(s, "set.glb", ks::single_region(s.triangle_count()), options);
  ASSERT_EQ(ranking.size(), 3u);
  for (const auto& pick : ranking) EXPECT_TRUE(pick.mirrored.empty());
  EXPECT_GT(ranking.back().unexplained, 0.05);
  // Asked for more than there is: every moving expression once ("still"
  // needs no example), and then nothing is left unexplained.
  options.count = 20;
  const auto all = ks::suggest_examples(s, "set.glb", ks::single_region(s.triangle_count()), options);
  EXPECT_EQ(all.size(), 7u);
  EXPECT_EQ(all.back().unexplained, 0.0);
}

TEST(Suggest, OnlyCandidatesArePickedAndUnknownOnesAreInputErrors) {
  const ks::BlendshapeSet s = motions_set();
  const ks::Regions one = ks::single_region(s.triangle_count());
  ks::SuggestOptions options;
  options.count = 2;
  options.candidates = {"surprise", "grin"};
  const auto ranking = ks::suggest_examples(s, "set.glb", one, options);
  ASSERT_EQ(ranking.size(), 2u);
  EXPECT_EQ((std::set<std::string>{ranking[0].name, ranking[1].name}), (std::set<std::string>{"surprise", "grin"}));
  options.candidates = {"frown"};
  try {
    ks::suggest_examples(s, "set.glb", one, options);
    FAIL() << "expected an InputError";
  } catch (const ks::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("set.glb"), std::string::npos);
  }
}

TEST(Suggest, ASetThatDoesNotMoveIsAnInputError) {
  ks::BlendshapeSet s;
  s.neutral = ks::testing::dome_grid(5);
  s.names = {"still"};
  s.shapes = {s.neutral.V};
  EXPECT_THROW(ks::suggest_examples(s, "still.glb", ks::single_region(s.triangle_count()), {}), ks::InputError);
}
