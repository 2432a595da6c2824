// Expression pairing: canonical names, pairs files and automatic matching.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "host/io/pairs.h"
#include "tests/support/test_support.h"
#include "tests/support/test_data.h"

namespace fs = std::filesystem;
using keysmith::canonical_name;
using keysmith::InputError;
using keysmith::NamePair;
using keysmith::testing::error_of;

namespace {

const std::string kData = KEYSMITH_DATA_DIR;
using Names = std::vector<std::string>;

std::string temp_file(const std::string& text) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const fs::path path = fs::temp_directory_path() /
                        ("keysmith_pairs_" + std::string(info->name()) + "_" + std::to_string(::getpid()) + ".tsv");
  std::ofstream(path) << text;
  return path.string();
}

const NamePair* find_source(const std::vector<NamePair>& pairs, const std::string& source) {
  for (const NamePair& p : pairs)
    if (p.source == source) return &p;
  return nullptr;
}

}  // namespace

TEST(Pairs, CanonicalNameNormalisesSpellingAndSide) {
  EXPECT_EQ(canonical_name("eyeBlinkLeft"), "eyeblink|l");
  EXPECT_EQ(canonical_name("eyeBlink_L"), "eyeblink|l");
  EXPECT_EQ(canonical_name("EyeBlink_Left"), "eyeblink|l");
  EXPECT_EQ(canonical_name("eyeBlink_l"), "eyeblink|l");
  EXPECT_EQ(canonical_name("eye_blink_LEFT"), "eyeblink|l");
  EXPECT_EQ(canonical_name("eyeBlink.L"), "eyeblink|l");
  EXPECT_EQ(canonical_name("eyeBlink-L"), "eyeblink|l");
  EXPECT_EQ(canonical_name("eyeBlinkRight"), "eyeblink|r");
  EXPECT_EQ(canonical_name("eyeBlink_R"), "eyeblink|r");
  EXPECT_EQ(canonical_name("eyeBlink_r"), "eyeblink|r");
  EXPECT_EQ(canonical_name("EyeBlink_Right"), "eyeblink|r");
  EXPECT_EQ(canonical_name("blink_right"), "blink|r");
  EXPECT_EQ(canonical_name("eyeBlink.R"), "eyeblink|r");
  EXPECT_EQ(canonical_name("eyeBlink-R"), "eyeblink|r");
  EXPECT_EQ(canonical_name("mouthRollLower"), "mouthrolllower");
  EXPECT_EQ(canonical_name("browInnerUp"), "browinnerup");
  EXPECT_EQ(canonical_name("Brow-Inner.Up"), "browinnerup");
  // Neither a doubled letter nor a bare side word is a side suffix.
  EXPECT_EQ(canonical_name("viseme_RR"), "visemerr");
  EXPECT_EQ(canonical_name("Left"), "left");
}

TEST(Pairs, ReadsRealPairsFile) {
  const std::string path = kData + "/pairs_makehuman_head_to_ict.tsv";
  REQUIRE_TEST_DATA(fs::exists(path));
  const std::vector<NamePair> pairs = keysmith::read_pairs(path);
  ASSERT_EQ(pairs.size(), 51u);
  EXPECT_EQ(pairs.front().source, "browDownLeft");
  EXPECT_EQ(pairs.front().target, Names{"browDown_L"});
  EXPECT_EQ(pairs.front().line, 1);
  const NamePair* brow = find_source(pairs, "browInnerUp");
  ASSERT_NE(brow, nullptr);
  EXPECT_EQ(brow->target, (Names{"browInnerUp_L", "browInnerUp_R"}));
  EXPECT_EQ(brow->target_label(), "browInnerUp_L+browInnerUp_R");
}

TEST(Pairs, ReadPairsAcceptsTabsSpacesAndComments) {
  const std::string path = temp_file(
      "# header comment\n"
      "\n"
      "jawOpen\tjaw open\n"                    // tab-separated: spaces belong to the name
      "smile   mouthSmile_L+mouthSmile_R\r\n"  // no tab: runs of spaces separate
      "  blink\t\teyeBlink  \n"
      "pucker\tmouthPucker_L + mouthPucker_R\n");
  const std::vector<NamePair> pairs = keysmith::read_pairs(path);
  ASSERT_EQ(pairs.size(), 4u);
  EXPECT_EQ(pairs[0].target, Names{"jaw open"});
  EXPECT_EQ(pairs[0].line, 3);
  EXPECT_EQ(pairs[1].source, "smile");
  EXPECT_EQ(pairs[1].target, (Names{"mouthSmile_L", "mouthSmile_R"}));
  EXPECT_EQ(pairs[2].source, "blink");
  EXPECT_EQ(pairs[2].target, Names{"eyeBlink"});
  EXPECT_EQ(pairs[3].target, (Names{"mouthPucker_L", "mouthPucker_R"}));
  EXPECT_EQ(pairs[3].line, 6);
  fs::remove(path);
}

TEST(Pairs, ReadPairsRejectsDuplicatesAndMalformedLines) {
  const std::string duplicate = temp_file("a\tb\nc\td\na\te\n");
  EXPECT_EQ(error_of([&] { keysmith::read_pairs(duplicate); }),
            duplicate + ": line 3: source name 'a' given twice (first on line 1)");
  fs::remove(duplicate);

  const std::string one_field = temp_file("a\tb\nlonely\n");
  EXPECT_EQ(error_of([&] { keysmith::read_pairs(one_field); }).rfind(one_field + ": line 2: ", 0), 0u);
  fs::remove(one_field);

  const std::string empty_part = temp_file("a\tb+\n");
  EXPECT_EQ(error_of([&] { keysmith::read_pairs(empty_part); }).rfind(empty_part + ": line 1: ", 0), 0u);
  fs::remove(empty_part);

  EXPECT_EQ(error_of([] {
              keysmith::read_pairs("/nonexistent-keysmith/pairs.tsv");
            }).rfind("/nonexistent-keysmith/pairs.tsv: cannot open file", 0),
            0u);
}

TEST(Pairs, ExplicitPairsKeepKnownSourcesAndCheckTargets) {
  const std::string path = temp_file("smile\tgrin\nblink\teyeBlink_L+eyeBlink_R\nwink\tgrin\n");
  const auto file_pairs = keysmith::read_pairs(path);
  const auto matched =
      keysmith::match_names({"blink", "smile", "frown"}, {"grin", "eyeBlink_L", "eyeBlink_R"}, file_pairs, path);
  ASSERT_EQ(matched.size(), 2u);  // in source order; no pair for frown, wink is not a source
  EXPECT_EQ(matched[0].source, "blink");
  EXPECT_EQ(matched[0].target, (Names{"eyeBlink_L", "eyeBlink_R"}));
  EXPECT_EQ(matched[1].source, "smile");
  EXPECT_EQ(matched[1].target, Names{"grin"});
  EXPECT_TRUE(matched[0].in_target && matched[1].in_target);
  fs::remove(path);
}

// A pairs file is a naming table: an entry whose target shape the target
// lacks still names the output (not an example); one naming neither a source
// nor a target shape, and a split with a part missing, are warnings.
TEST(Pairs, PairsFileIsANamingTable) {
  const std::string path = temp_file("smile\tgrin\nblink\teyeBlink_L+eyeBlink_R\nfrown\tsulk\nwink\tsquint\n");
  const auto file_pairs = keysmith::read_pairs(path);
  std::vector<std::string> warnings;
  const auto matched =
      keysmith::match_names({"blink", "smile", "frown"}, {"grin", "eyeBlink_L"}, file_pairs, path, &warnings);
  ASSERT_EQ(matched.size(), 3u);
  EXPECT_FALSE(matched[0].in_target);  // eyeBlink_R missing
  EXPECT_TRUE(matched[1].in_target);
  EXPECT_FALSE(matched[2].in_target);  // sulk: only a name for the output
  EXPECT_EQ(keysmith::output_name("frown", matched), "sulk");
  EXPECT_EQ(keysmith::pairs_in_target(matched).size(), 1u);
  EXPECT_EQ(warnings, (std::vector<std::string>{
                          path + ": line 2: only some parts of 'eyeBlink_L+eyeBlink_R' are target shapes: not a "
                                 "training example",
                          path + ": line 4: 'wink' -> 'squint' names neither a source expression nor a target shape"}));
  fs::remove(path);
}

TEST(Pairs, AutomaticMatchingPrefersExactThenCanonicalThenHalves) {
  const Names targets = {"jawOpen", "eyeBlink_L", "eyeBlink_R", "cheekPuff_L", "cheekPuff_R", "mouthLeft"};
  const auto matched = keysmith::match_names(
      {"eyeBlinkRight", "jawOpen", "cheekPuff", "mouthLeft", "tongueOut", "eyeBlinkLeft"}, targets, std::nullopt);
  ASSERT_EQ(matched.size(), 5u);
  EXPECT_EQ(matched[0].source, "eyeBlinkRight");
  EXPECT_EQ(matched[0].target, Names{"eyeBlink_R"});
  EXPECT_EQ(matched[1].target, Names{"jawOpen"});
  EXPECT_EQ(matched[2].target, (Names{"cheekPuff_L", "cheekPuff_R"}));
  EXPECT_EQ(matched[3].target, Names{"mouthLeft"});
  EXPECT_EQ(matched[4].source, "eyeBlinkLeft");
  EXPECT_EQ(matched[4].target, Names{"eyeBlink_L"});
}

TEST(Pairs, AmbiguousCanonicalMatchIsInputErrorUnlessExact) {
  const Names targets = {"eyeBlink_L", "EyeBlink_Left"};
  const std::string what = error_of([&] { keysmith::match_names({"eyeBlinkLeft"}, targets, std::nullopt); });
  EXPECT_NE(what.find("'eyeBlink_L'"), std::string::npos) << what;
  EXPECT_NE(what.find("'EyeBlink_Left'"), std::string::npos) << what;
  const auto exact = keysmith::match_names({"EyeBlink_Left"}, targets, std::nullopt);
  ASSERT_EQ(exact.size(), 1u);
  EXPECT_EQ(exact[0].target, Names{"EyeBlink_Left"});
}

// Automatic matching of the real MakeHuman names to the real ICT names
// reproduces the hand-made pairs file exactly.
TEST(Pairs, AutomaticMatchingOfMakeHumanToIctEqualsThePairsFile) {
  REQUIRE_TEST_DATA(fs::exists(kData + "/ict/ict_face.glb"));
  const Names source = keysmith::read_gltf(kData + "/makehuman/makehuman_head.glb").names;
  const Names target = keysmith::read_gltf(kData + "/ict/ict_face.glb").names;
  const auto matched = keysmith::match_names(source, target, std::nullopt);
  const NamePair* blink = find_source(matched, "eyeBlinkLeft");
  ASSERT_NE(blink, nullptr);
  EXPECT_EQ(blink->target, Names{"eyeBlink_L"});
  const NamePair* brow = find_source(matched, "browInnerUp");
  ASSERT_NE(brow, nullptr);
  EXPECT_EQ(brow->target, (Names{"browInnerUp_L", "browInnerUp_R"}));

  const auto file = keysmith::read_pairs(kData + "/pairs_makehuman_head_to_ict.tsv");
  ASSERT_EQ(matched.size(), file.size());
  for (size_t k = 0; k < file.size(); ++k) {
    EXPECT_EQ(matched[k].source, file[k].source);
    EXPECT_EQ(matched[k].target, file[k].target) << file[k].source;
  }
  // The explicit file resolves to the same pairs.
  const auto explicit_matched = keysmith::match_names(source, target, file, "pairs.tsv");
  ASSERT_EQ(explicit_matched.size(), 51u);
}
