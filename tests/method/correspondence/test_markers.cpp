// Marker files, the similarity fitted to them, and markers proposed
// from what two characters share (host/io/markers.h, host/method/correspondence/similarity.h,
// host/method/correspondence/auto_markers.h).
#include <gtest/gtest.h>

#include <unistd.h>
#include "tests/support/cli_runner.h"

#include <Eigen/Geometry>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>
#include <random>

#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "host/io/markers.h"
#include "host/io/pairs.h"
#include "host/method/correspondence/auto_markers.h"
#include "host/method/correspondence/correspondence_solve.h"
#include "host/method/correspondence/similarity.h"
#include "tests/support/synthetic_face.h"
#include "tests/support/test_support.h"
#include "tests/support/test_data.h"

namespace fs = std::filesystem;
namespace ks = keysmith;
using keysmith::testing::error_of;

namespace {

const std::string kData = std::string(KEYSMITH_DATA_DIR);

// A file in a fresh temporary folder per test, removed afterwards.
class TempFile {
 public:
  explicit TempFile(const std::string& content) {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = (fs::temp_directory_path() / ("keysmith_" + std::string(info->test_suite_name()) + "_" + info->name() +
                                          "_" + std::to_string(::getpid()) + ".txt"))
                .string();
    std::ofstream(path_) << content;
  }
  ~TempFile() { fs::remove(path_); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

}  // namespace

TEST(Markers, OnlyALeadingHashIsAComment) {
  // A '#' later in the line is part of the label (read_text_lines' whole-line comments).
  const TempFile f("  # 1 2 commented out\n3 4 lip#upper\r\n");
  const auto m = ks::read_markers(f.path(), 10, 10);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].source_vertex, 3);
  EXPECT_EQ(m[0].target_vertex, 4);
  EXPECT_EQ(m[0].label, "lip#upper");
  EXPECT_EQ(m[0].line, 2);
}

TEST(Markers, ReadsTheSharedFormat) {
  const TempFile f("# a comment\n\n297 4841 nose_tip\n  164\t979   nose bridge  \n5 6\n");
  const auto m = ks::read_markers(f.path(), 300, 5000);
  ASSERT_EQ(m.size(), 3u);
  EXPECT_EQ(m[0].source_vertex, 297);
  EXPECT_EQ(m[0].target_vertex, 4841);
  EXPECT_EQ(m[0].label, "nose_tip");
  EXPECT_EQ(m[0].line, 3);
  EXPECT_EQ(m[1].label, "nose bridge");  // the rest of the line, trimmed
  EXPECT_EQ(m[2].label, "");
}

TEST(Markers, WriteThenReadIsTheSame) {
  const TempFile f("");
  const std::vector<ks::Marker> markers = {{1, 2, "a", 0}, {3, 4, "b c", 0}, {5, 6, "", 0}};
  ks::write_markers(f.path(), markers, {"made by a test", "second line"});
  const auto back = ks::read_markers(f.path(), 10, 10);
  ASSERT_EQ(back.size(), markers.size());
  for (size_t k = 0; k < markers.size(); ++k) {
    EXPECT_EQ(back[k].source_vertex, markers[k].source_vertex);
    EXPECT_EQ(back[k].target_vertex, markers[k].target_vertex);
    EXPECT_EQ(back[k].label, markers[k].label);
  }
}

TEST(Markers, BadFilesGetOneLineErrorsNamingFileAndLine) {
  const auto read_error = [](const std::string& content) {
    const TempFile f(content);
    const std::string e = error_of([&] { ks::read_markers(f.path(), 100, 200); });
    EXPECT_EQ(e.rfind(f.path() + ": ", 0), 0u) << e;  // starts with the path
    EXPECT_EQ(e.find('\n'), std::string::npos) << e;
    return e;
  };
  EXPECT_NE(read_error("# c\n1 2 a\n100 3 b\n")
                .find("line 3: marker 'b': source vertex 100 is out of range (the source "
                      "has 100 vertices)"),
            std::string::npos);
  EXPECT_NE(read_error("1 200 a\n").find("line 1: marker 'a': target vertex 200 is out of range"), std::string::npos);
  EXPECT_NE(read_error("-1 2 a\n").find("source vertex -1 is out of range"), std::string::npos);
  EXPECT_NE(read_error("1 2 a\n1 3 b\n").find("line 2: marker 'b': source vertex 1 is already used by line 1"),
            std::string::npos);
  EXPECT_NE(read_error("1 2 a\n\n4 2 b\n").find("line 3: marker 'b': target vertex 2 is already used by line 1"),
            std::string::npos);
  EXPECT_NE(read_error("1 x a\n").find("line 1: expected 'source_vertex target_vertex label', the target vertex 'x' "
                                       "is not an integer"),
            std::string::npos);
  EXPECT_NE(read_error("12\n").find("line 1: expected"), std::string::npos);
  EXPECT_NE(read_error("1.5 2\n").find("the source vertex '1.5' is not an integer"), std::string::npos);
  EXPECT_NE(read_error("# only comments\n").find("no marker pairs"), std::string::npos);
  EXPECT_NE(error_of([] {
              ks::read_markers("/nonexistent/markers.txt", 1, 1);
            }).find("/nonexistent/markers.txt: cannot open file"),
            std::string::npos);
}

// Umeyama recovers a known similarity exactly, including Godette's case: a
// 180-degree turn about Y and a decimetre-to-metre scale.
TEST(MarkersSimilarity, RecoversAKnownSimilarity) {
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::MatrixXd S(12, 3);
  for (Eigen::Index r = 0; r < S.rows(); ++r) S.row(r) << u(rng), u(rng), u(rng);
  for (const double angle : {180.0, 37.0, 0.0}) {
    ks::Similarity truth;
    truth.scale = 0.1857;
    truth.rotation = Eigen::AngleAxisd(angle * std::numbers::pi / 180.0, Eigen::Vector3d(0.1, 1.0, 0.05).normalized())
                         .toRotationMatrix();
    truth.translation << 0.3, -1.2, 0.05;
    const ks::SimilarityFit fit = ks::fit_similarity(S, truth.apply(S), "m.txt");
    // 1e-9: exact data, so only rounding of the SVD remains.
    EXPECT_NEAR(fit.transform.scale, truth.scale, 1e-9);
    EXPECT_LT((fit.transform.rotation - truth.rotation).norm(), 1e-9) << angle;
    EXPECT_LT((fit.transform.translation - truth.translation).norm(), 1e-9);
    EXPECT_LT(fit.residual.maxCoeff(), 1e-9);
    EXPECT_NEAR(fit.rotation_degrees, angle, 1e-6);
  }
}

TEST(MarkersSimilarity, TooFewOrCollinearMarkersAreInputErrors) {
  Eigen::MatrixXd two(2, 3);
  two << 0, 0, 0, 1, 0, 0;
  EXPECT_NE(error_of([&] {
              ks::fit_similarity(two, two, "m.txt");
            }).find("m.txt: 2 marker pairs; the alignment needs at least 3 that do not lie on a line"),
            std::string::npos);
  Eigen::MatrixXd line(5, 3);
  for (int r = 0; r < 5; ++r) line.row(r) << r, 2.0 * r, -r;
  Eigen::MatrixXd plane = line;
  plane(2, 2) += 1.0;
  EXPECT_NE(error_of([&] {
              ks::fit_similarity(line, plane, "m.txt");
            }).find("m.txt: the 5 markers lie (nearly) on a line on the source"),
            std::string::npos);
  EXPECT_NE(error_of([&] { ks::fit_similarity(plane, line, "m.txt"); }).find("(nearly) on a line on the target"),
            std::string::npos);
  // Nearly: 1e-4 of the spread off the line.
  Eigen::MatrixXd nearly = line;
  nearly(2, 0) += 4e-4;
  EXPECT_NE(error_of([&] { ks::fit_similarity(nearly, plane, "m.txt"); }).find("(nearly) on a line"),
            std::string::npos);
  EXPECT_EQ(error_of([&] { ks::fit_similarity(plane, plane, "m.txt"); }), "(no InputError)");
}

// A marker file that cannot fix the alignment fails the whole correspondence
// with the same clear error.
TEST(MarkersSimilarity, CorrespondenceRejectsMarkersThatCannotAlign) {
  ks::Mesh source = ks::testing::dome_grid(9), target = ks::testing::dome_grid(7);
  const std::vector<ks::Marker> two = {{0, 0, "a", 1}, {80, 48, "b", 2}};
  EXPECT_NE(error_of([&] {
              ks::solve_correspondence(source, target, two, "two.txt");
            }).find("two.txt: 2 marker pairs; the alignment needs at least 3"),
            std::string::npos);
  // Flat grids, three markers along their first row.
  source.V.col(2).setZero();
  target.V.col(2).setZero();
  const std::vector<ks::Marker> row = {{0, 0, "a", 1}, {4, 3, "b", 2}, {8, 6, "c", 3}};
  EXPECT_NE(error_of([&] {
              ks::solve_correspondence(source, target, row, "line.txt");
            }).find("line.txt: the 3 markers lie (nearly) on a line"),
            std::string::npos);
}

namespace {

// Two synthetic faces of different tessellation whose same-named expressions
// move the same places; the target is the source's surface scaled by 0.2 and
// turned to face -Z, as Godette. `target_param` keeps the target vertices'
// parameter points.
struct SyntheticCharacters {
  ks::BlendshapeSet source, target;
  Eigen::MatrixXd target_param;
  double scale = 0.2;
};

SyntheticCharacters synthetic_characters() {
  SyntheticCharacters c;
  c.source.neutral = ks::testing::dome_grid(31);
  c.target.neutral = ks::testing::dome_grid(21);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitY()).toRotationMatrix();
  c.target_param = c.target.neutral.V;
  c.target.neutral.V = c.scale * (c.target_param * R.transpose());
  struct Feature {
    const char* source_name;
    const char* target_name;
    double x, y;
  };
  const Feature features[] = {
      {"eyeBlinkLeft", "eyeBlink_L", 0.45, 0.45}, {"eyeBlinkRight", "eyeBlink_R", -0.45, 0.45},
      {"jawOpen", "jawOpen", 0.0, -0.7},          {"mouthSmileLeft", "mouthSmile_L", 0.4, -0.4},
      {"browInnerUp", "browInnerUp", 0.0, 0.75},  {"mouthSmileRight", "mouthSmile_R", -0.4, -0.4}};
  for (const Feature& f : features) {
    c.source.names.push_back(f.source_name);
    c.source.shapes.push_back(c.source.neutral.V + ks::testing::bump(c.source.neutral.V, f.x, f.y, 0.15, {0, 0, 0.05}));
    c.target.names.push_back(f.target_name);
    const Eigen::MatrixXd D = ks::testing::bump(c.target_param, f.x, f.y, 0.15, {0, 0, 0.05});
    c.target.shapes.push_back(c.target.neutral.V + c.scale * (D * R.transpose()));
  }
  return c;
}

}  // namespace

TEST(MarkersAuto, PairsTheFeaturesThatSameNamedExpressionsMove) {
  const SyntheticCharacters c = synthetic_characters();
  const auto names = ks::match_names(c.source.names, c.target.names, std::nullopt);
  ASSERT_EQ(names.size(), 6u);
  const ks::ProposedMarkers p = ks::propose_markers(c.source, c.target, names, {}, "target.glb");
  EXPECT_NEAR(p.similarity.transform.scale, c.scale, 0.02 * c.scale);
  EXPECT_GT(std::abs(p.similarity.rotation_degrees), 175.0);
  int cues = 0;
  for (const ks::Marker& m : p.markers) {
    // Same parameter point on both grids, up to half a source grid step
    // plus half a target step (the peaks snap to vertices).
    const Eigen::Vector2d s = c.source.neutral.V.row(m.source_vertex).head<2>();
    const Eigen::Vector2d t = c.target_param.row(m.target_vertex).head<2>();
    if (m.label.ends_with("_peak")) {
      ++cues;
      EXPECT_LT((s - t).norm(), 0.5 * (2.0 / 30 + 2.0 / 20) * std::sqrt(2.0) + 1e-9) << m.label;
    }
  }
  EXPECT_EQ(cues, 6);
}

// The commands as users run them: `markers` proposes a file, `transfer`
// uses it and saves the correspondence, the second run loads it, and bad
// markers get exit code 2 with one error line naming the file.
class MarkersCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("keysmith_markers_cli_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    const SyntheticCharacters c = synthetic_characters();
    ks::write_glb(c.source, path("source.glb"));
    ks::write_glb(c.target, path("target.glb"));
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  using Run = keysmith::testing::CliRun;
  Run run(const std::string& args) const { return keysmith::testing::run_keysmith(args, dir_); }
  std::string pair_args() const { return "--source " + path("source.glb") + " --target " + path("target.glb"); }

 private:
  fs::path dir_;
};

TEST_F(MarkersCli, ProposeThenTransferThenReuseTheCorrespondence) {
  const Run proposed = run("markers " + pair_args() + " --out " + path("m.txt"));
  ASSERT_EQ(proposed.code, 0) << proposed.err;
  EXPECT_NE(proposed.err.find("note: correspondence: fit residual mean"), std::string::npos) << proposed.err;
  const auto markers = ks::read_markers(path("m.txt"), 31 * 31, 21 * 21);
  EXPECT_GE(markers.size(), 6u);

  const std::string job = "transfer " + pair_args() + " --markers " + path("m.txt") + " --correspondence " +
                          path("c.txt") + " --backend cpu --out ";
  const Run first = run(job + path("a.glb"));
  ASSERT_EQ(first.code, 0) << first.err;
  EXPECT_NE(first.err.find("and saved to " + path("c.txt")), std::string::npos) << first.err;
  EXPECT_NE(first.err.find("target triangles matched"), std::string::npos) << first.err;
  const Run second = run(job + path("b.glb"));
  ASSERT_EQ(second.code, 0) << second.err;
  EXPECT_NE(second.err.find("correspondence: loaded from " + path("c.txt")), std::string::npos) << second.err;
  const ks::BlendshapeSet a = ks::read_gltf(path("a.glb")), b = ks::read_gltf(path("b.glb"));
  ASSERT_EQ(a.shapes.size(), 6u);
  for (size_t k = 0; k < a.shapes.size(); ++k) EXPECT_EQ(a.shapes[k], b.shapes[k]) << a.names[k];
}

TEST_F(MarkersCli, BadMarkersAreBadInputAndCorrespondenceNeedsMarkers) {
  std::ofstream(path("bad.txt")) << "# one pair out of range\n0 0 a\n5000 1 b\n";
  const Run bad =
      run("transfer " + pair_args() + " --markers " + path("bad.txt") + " --backend cpu --out " + path("o.glb"));
  EXPECT_EQ(bad.code, 2) << bad.err;
  EXPECT_EQ(bad.err, "error: " + path("bad.txt") +
                         ": line 3: marker 'b': source vertex 5000 is out of range (the source has 961 vertices)\n");
  EXPECT_FALSE(fs::exists(path("o.glb")));
  std::ofstream(path("two.txt")) << "0 0 a\n960 440 b\n";
  const Run two =
      run("transfer " + pair_args() + " --markers " + path("two.txt") + " --backend cpu --out " + path("o.glb"));
  EXPECT_EQ(two.code, 2) << two.err;
  EXPECT_NE(two.err.find(path("two.txt") + ": 2 marker pairs; the alignment needs at least 3"), std::string::npos)
      << two.err;
  const Run usage = run("transfer " + pair_args() + " --correspondence " + path("c.txt") + " --out " + path("o.glb"));
  EXPECT_EQ(usage.code, 1) << usage.err;
  EXPECT_NE(usage.err.find("--correspondence needs --markers"), std::string::npos) << usage.err;
}

// The real pair: how many of the 61 hand-made markers MakeHuman -> ICT face
// the proposed ones reproduce, directly and through the correspondence they
// give. The distance: 10% of ICT's outer-canthus distance (8.9 cm).
TEST(MarkersAuto, RealMakeHumanToIctFaceReproducesMostGivenMarkers) {
  REQUIRE_TEST_DATA(fs::exists(kData + "/ict/ict_face.glb"));
  const std::string target_path = kData + "/ict/ict_face.glb", pairs_path = kData + "/pairs_makehuman_head_to_ict.tsv";
  const ks::BlendshapeSet source = ks::read_gltf(kData + "/makehuman/makehuman_head.glb");
  const ks::BlendshapeSet target = ks::read_gltf(target_path);
  const auto given =
      ks::read_markers(kData + "/markers_makehuman_head_to_ict_face.txt", source.vertex_count(), target.vertex_count());
  const auto names = ks::match_names(source.names, target.names, ks::read_pairs(pairs_path), pairs_path);
  const ks::ProposedMarkers p = ks::propose_markers(source, target, names, {}, target_path);
  const double reach = 0.89;  // cm
  const Eigen::MatrixXd PS = p.similarity.transform.apply(source.neutral.V);
  int direct = 0;
  for (const ks::Marker& g : given)
    for (const ks::Marker& m : p.markers)
      if ((PS.row(m.source_vertex) - PS.row(g.source_vertex)).norm() <= reach &&
          (target.neutral.V.row(m.target_vertex) - target.neutral.V.row(g.target_vertex)).norm() <= reach) {
        ++direct;
        break;
      }
  const ks::CorrespondenceSolve solved =
      ks::solve_correspondence(source.neutral, target.neutral, p.markers, "proposed");
  int mapped = 0;
  for (const ks::Marker& g : given)
    if ((solved.deformed_source.row(g.source_vertex) - target.neutral.V.row(g.target_vertex)).norm() <= reach) ++mapped;
  keysmith::testing::record("measured", "MakeHuman -> ict_face: ", p.markers.size(), " proposed markers; of the 61 given, ", direct, " have a proposed marker within ", reach, " cm on both meshes, ", mapped, " are carried within ", reach, " cm by the correspondence of the proposed markers");
  RecordProperty("proposed", static_cast<int>(p.markers.size()));
  RecordProperty("given_direct", direct);
  RecordProperty("given_mapped", mapped);
  EXPECT_GE(p.markers.size(), 20u);
  EXPECT_GT(mapped, static_cast<int>(given.size()) / 2);  // most landmarks
  EXPECT_GE(direct, 15);
}
