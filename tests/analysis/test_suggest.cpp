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
  const auto ranking = ks::suggest_examples(s, "set.glb", one, options).picks;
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
  const auto ranking = ks::suggest_examples(s, "set.glb", ks::single_region(s.triangle_count()), options).picks;
  ASSERT_EQ(ranking.size(), 3u);
  for (const auto& pick : ranking) EXPECT_TRUE(pick.mirrored.empty());
  EXPECT_GT(ranking.back().unexplained, 0.05);
  // Asked for more than there is: every moving expression once ("still"
  // needs no example), and then nothing is left unexplained.
  options.count = 20;
  const auto all = ks::suggest_examples(s, "set.glb", ks::single_region(s.triangle_count()), options).picks;
  EXPECT_EQ(all.size(), 7u);
  EXPECT_EQ(all.back().unexplained, 0.0);
}

TEST(Suggest, OnlyCandidatesArePickedAndUnknownOnesAreInputErrors) {
  const ks::BlendshapeSet s = motions_set();
  const ks::Regions one = ks::single_region(s.triangle_count());
  ks::SuggestOptions options;
  options.count = 2;
  options.candidates = {"surprise", "grin"};
  const auto ranking = ks::suggest_examples(s, "set.glb", one, options).picks;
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

// Greedy ranking: started from the examples an artist has, it goes on as the
// ranking from scratch goes on after picking them. So given its first pick,
// the ranking continues with its own second and third picks, and what the
// given example leaves unexplained is the first pick's score.
TEST(Suggest, TheExamplesAnArtistHasContinueTheRanking) {
  const ks::BlendshapeSet s = motions_set();
  const ks::Regions one = ks::single_region(s.triangle_count());
  ks::SuggestOptions options;
  options.count = 3;
  const ks::SuggestionRanking fresh = ks::suggest_examples(s, "set.glb", one, options);
  ASSERT_EQ(fresh.picks.size(), 3u);
  EXPECT_TRUE(fresh.have.empty());
  EXPECT_EQ(fresh.unexplained_by_have, 1.0);

  options.have = {fresh.picks[0].name};
  options.count = 2;
  const ks::SuggestionRanking next = ks::suggest_examples(s, "set.glb", one, options);
  std::vector<std::string> have = {fresh.picks[0].name};
  if (!fresh.picks[0].mirrored.empty()) have.push_back(fresh.picks[0].mirrored);
  EXPECT_EQ(next.have, have);
  EXPECT_NEAR(next.unexplained_by_have, fresh.picks[0].unexplained, 1e-12);
  ASSERT_EQ(next.picks.size(), 2u);
  for (size_t k = 0; k < 2; ++k) {
    EXPECT_EQ(next.picks[k].name, fresh.picks[k + 1].name);
    EXPECT_EQ(next.picks[k].mirrored, fresh.picks[k + 1].mirrored);
    EXPECT_NEAR(next.picks[k].unexplained, fresh.picks[k + 1].unexplained, 1e-12);
  }

  // Both brows given: neither is picked again, and the two picks left
  // (mirrored smile, jaw) cover the rest.
  options.have = {"browUpLeft", "browUpRight"};
  const ks::SuggestionRanking brows = ks::suggest_examples(s, "set.glb", one, options);
  EXPECT_EQ(brows.have, options.have);
  std::set<std::string> covered;
  for (const auto& pick : brows.picks) {
    covered.insert(pick.name);
    if (!pick.mirrored.empty()) covered.insert(pick.mirrored);
  }
  EXPECT_EQ(covered, (std::set<std::string>{"smileLeft", "smileRight", "jawOpen"}));
  EXPECT_LT(brows.picks.back().unexplained, 1e-3);
  EXPECT_GT(brows.unexplained_by_have, brows.picks.front().unexplained);

  options.have = {"jawOpn"};
  try {
    ks::suggest_examples(s, "set.glb", one, options);
    FAIL() << "expected an InputError";
  } catch (const ks::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("set.glb"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("did you mean 'jawOpen'"), std::string::npos) << e.what();
  }
}

TEST(Suggest, ASetThatDoesNotMoveIsAnInputError) {
  ks::BlendshapeSet s;
  s.neutral = ks::testing::dome_grid(5);
  s.names = {"still"};
  s.shapes = {s.neutral.V};
  EXPECT_THROW(ks::suggest_examples(s, "still.glb", ks::single_region(s.triangle_count()), {}), ks::InputError);
}
