// The marker-driven correspondence (docs/method.md §1, Sumner §5) on a
// synthetic pair with a known warp and another tessellation, on the real
// characters of data/, parts that stay at rest, and the cache file.
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <numbers>

#include "compute/kernels.h"
#include "host/analysis/evaluate.h"
#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "host/io/markers.h"
#include "host/io/pairs.h"
#include "host/method/correspondence/correspondence_cache.h"
#include "host/method/correspondence/correspondence_solve.h"
#include "host/method/pipeline.h"
#include "tests/support/shared_pairs.h"
#include "tests/support/synthetic_face.h"
#include "tests/support/test_support.h"
#include "tests/support/test_data.h"

namespace fs = std::filesystem;
namespace ks = keysmith;

namespace {

const std::string kData = std::string(KEYSMITH_DATA_DIR);

#define REQUIRE_DATA() REQUIRE_TEST_DATA(fs::exists(kData + "/ict/ict.glb") && fs::exists(kData + "/godette/godette_face.glb"))

// The synthetic pair. The source is the dome grid (31 x 31) over the
// parameter square [-1, 1]^2. The target is the same surface under a known
// warp: a smooth non-rigid stretch w, then a similarity (a 180-degree turn
// about Y, scale 0.1, a shift) as between MakeHuman and Godette; it is
// sampled on a 21 x 21 grid with the other diagonal, so no target vertex but
// the markers' shares a parameter point with a source vertex off the 0.2 lattice.
constexpr int kSourceN = 31, kTargetN = 21;

Eigen::Vector3d dome(double u, double v) { return {u, v, 0.4 * std::exp(-(u * u + v * v))}; }

struct Warp {
  Eigen::Matrix3d R = Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitY()).toRotationMatrix();
  double s = 0.1;
  Eigen::Vector3d t = {0.2, -0.3, 0.5};
  Eigen::Vector3d operator()(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d w(1.1 * p.x() + 0.04 * p.y() * p.y(), 0.92 * p.y(), 1.2 * p.z() + 0.03 * p.x() * p.x());
    return s * R * w + t;
  }
};

// Grid over the parameter square; `flip` splits each cell along the other diagonal.
ks::Mesh grid(int n, bool flip, const std::function<Eigen::Vector3d(double, double)>& at) {
  ks::Mesh m;
  m.V.resize(n * n, 3);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) m.V.row(j * n + i) = at(-1.0 + 2.0 * i / (n - 1), -1.0 + 2.0 * j / (n - 1)).transpose();
  m.F.resize(2 * (n - 1) * (n - 1), 3);
  int t = 0;
  for (int j = 0; j + 1 < n; ++j)
    for (int i = 0; i + 1 < n; ++i) {
      const int a = j * n + i, b = a + 1, c = a + n + 1, d = a + n;
      if (flip) {
        m.F.row(t++) << a, b, d;
        m.F.row(t++) << b, c, d;
      } else {
        m.F.row(t++) << a, b, c;
        m.F.row(t++) << a, c, d;
      }
    }
  return m;
}

Eigen::Vector2d param(int n, int vertex) {
  return {-1.0 + 2.0 * (vertex % n) / (n - 1), -1.0 + 2.0 * (vertex / n) / (n - 1)};
}

struct SyntheticPair {
  Warp warp;
  ks::BlendshapeSet source, target;
  std::vector<ks::Marker> markers;
};

SyntheticPair synthetic_pair() {
  SyntheticPair p;
  p.source.neutral = grid(kSourceN, false, dome);
  p.target.neutral = grid(kTargetN, true, [&](double u, double v) { return p.warp(dome(u, v)); });
  const Eigen::MatrixXd& V = p.source.neutral.V;
  p.source.names = {"raise", "side"};
  p.source.shapes = {V + ks::testing::bump(V, 0.3, 0.4, 0.35, {0.0, 0.06, 0.05}),
                     V + ks::testing::bump(V, -0.4, -0.3, 0.35, {0.07, 0.0, -0.03})};
  // Markers at parameter points on both lattices (multiples of 0.2 on the
  // source's step 1/15 and the target's step 1/10), inside the square.
  const double at[][2] = {{-0.8, -0.8}, {0.0, -0.8}, {0.8, -0.8},  {-0.8, 0.0}, {0.0, 0.0},  {0.8, 0.0}, {-0.8, 0.8},
                          {0.0, 0.8},   {0.8, 0.8},  {-0.4, -0.4}, {0.4, 0.4},  {0.4, -0.4}, {-0.4, 0.4}};
  for (const auto& uv : at) {
    const auto index = [&](int n) {
      const int i = static_cast<int>(std::lround((uv[0] + 1.0) * (n - 1) / 2.0));
      const int j = static_cast<int>(std::lround((uv[1] + 1.0) * (n - 1) / 2.0));
      return j * n + i;
    };
    p.markers.push_back({index(kSourceN), index(kTargetN), "", 0});
  }
  return p;
}

// The correspondence that the construction knows: each target triangle's
// centroid and each target vertex lie at a known parameter point, hence on a
// known source triangle with known barycentric weights; the alignment is the
// warp's similarity.
ks::Correspondence known_correspondence(const SyntheticPair& p) {
  const int n = kSourceN;
  const auto locate = [&](const Eigen::Vector2d& uv, int& triangle, Eigen::Vector3d& w) {
    const double x = (uv.x() + 1.0) * (n - 1) / 2.0, y = (uv.y() + 1.0) * (n - 1) / 2.0;
    const int i = std::min(n - 2, static_cast<int>(x)), j = std::min(n - 2, static_cast<int>(y));
    const double fx = x - i, fy = y - j;
    triangle = 2 * (j * (n - 1) + i);
    if (fy <= fx) {
      w << 1 - fx, fx - fy, fy;  // in (a, b, c)
    } else {
      ++triangle;
      w << 1 - fy, fx, fy - fx;  // in (a, c, d)
    }
  };
  ks::Correspondence c;
  c.kind = "known";
  c.scale = p.warp.s;
  c.rotation = p.warp.R;
  c.translation = p.warp.t;
  const Eigen::MatrixXi& TF = p.target.neutral.F;
  c.source_triangle.resize(TF.rows());
  c.target_triangle.resize(TF.rows());
  for (Eigen::Index i = 0; i < TF.rows(); ++i) {
    const Eigen::Vector2d uv =
        (param(kTargetN, TF(i, 0)) + param(kTargetN, TF(i, 1)) + param(kTargetN, TF(i, 2))) / 3.0;
    int t;
    Eigen::Vector3d w;
    locate(uv, t, w);
    c.source_triangle(i) = t;
    c.target_triangle(i) = static_cast<int>(i);
  }
  c.vertex_source.resize(p.target.vertex_count(), 3);
  c.vertex_weight.resize(p.target.vertex_count(), 3);
  for (int v = 0; v < p.target.vertex_count(); ++v) {
    int t;
    Eigen::Vector3d w;
    locate(param(kTargetN, v), t, w);
    c.vertex_source.row(v) = p.source.neutral.F.row(t);
    c.vertex_weight.row(v) = w.transpose();
  }
  return c;
}

const ks::ShapeResult& find(const ks::JobResult& r, const std::string& name) {
  for (const auto& s : r.shapes)
    if (s.name == name) return s;
  throw std::runtime_error("no result " + name);
}

void report(const std::string& what, const ks::CorrespondenceQuality& q) {
  keysmith::testing::record("measured", what, ": fit residual mean ", q.residual_mean, "%, p95 ", q.residual_p95, "%, max ", q.residual_max, "% of the diagonal over ", q.fitted_vertices, " of ", q.source_vertices, " source vertices; ", q.matched_triangles, " of ", q.corresponded_triangles, " corresponded target triangles matched (", q.target_triangles, " in all); ", q.seconds, " s");
  ::testing::Test::RecordProperty("residual_mean_percent", std::to_string(q.residual_mean));
  ::testing::Test::RecordProperty("residual_p95_percent", std::to_string(q.residual_p95));
  ::testing::Test::RecordProperty("matched_triangles", q.matched_triangles);
  ::testing::Test::RecordProperty("seconds", std::to_string(q.seconds));
}

}  // namespace

// The fit recovers the warp: every source vertex lands where the warp sends
// it, although no target vertex but the markers' sits there.
TEST(CorrespondenceSynthetic, RecoversAKnownWarpOnAnotherTessellation) {
  const SyntheticPair p = synthetic_pair();
  const ks::CorrespondenceSolve solved = ks::solve_correspondence(p.source.neutral, p.target.neutral, p.markers, "m");
  const ks::CorrespondenceQuality& q = solved.quality;
  report("synthetic", q);
  const double diagonal = ks::bounding_box_diagonal(p.target.neutral.V);
  EXPECT_LT(q.residual_mean, 0.5);
  EXPECT_EQ(q.matched_triangles, p.target.triangle_count());
  EXPECT_GT(q.fitted_vertices, p.source.vertex_count() / 2);
  // Distance of each fitted source vertex from its image under the warp.
  double sum = 0, worst = 0;
  for (int v = 0; v < p.source.vertex_count(); ++v) {
    const Eigen::Vector2d uv = param(kSourceN, v);
    const double d = (solved.deformed_source.row(v).transpose() - p.warp(dome(uv.x(), uv.y()))).norm() / diagonal;
    sum += d, worst = std::max(worst, d);
  }
  const double mean = 100.0 * sum / p.source.vertex_count();
  keysmith::testing::record("measured", "synthetic: distance from the warp's image mean ", mean, "%, max ", 100 * worst, "% of the diagonal");
  RecordProperty("warp_error_mean_percent", std::to_string(mean));
  EXPECT_LT(mean, 0.5);
  EXPECT_LT(100 * worst, 2.0);
}

// Transfer through the fitted correspondence gives what transfer through the
// known one gives. Tolerance: 3% of the expressions' largest displacement
// (mean over vertices), 10% at any vertex; the fitted correspondence pairs
// triangles a fraction of a triangle away from the known ones, so the
// gradients it picks differ slightly where the bumps curve most.
TEST(CorrespondenceSynthetic, TransferThroughItMatchesTheKnownCorrespondence) {
  const SyntheticPair p = synthetic_pair();
  const ks::CorrespondenceSolve solved = ks::solve_correspondence(p.source.neutral, p.target.neutral, p.markers, "m");
  const ks::Correspondence known = known_correspondence(p);
  auto backend = ks::make_reference_backend();
  const ks::JobOptions options;
  const auto run = [&](const ks::Correspondence& c) {
    return ks::run_transfer(p.source, "source", p.target, "target", {}, &c, *backend, options);
  };
  const ks::JobResult fitted = run(solved.correspondence), expected = run(known);
  ASSERT_EQ(fitted.failed_count(), 0);
  for (const std::string& name : p.source.names) {
    const Eigen::MatrixXd& X = find(fitted, name).X;
    const Eigen::MatrixXd& E = find(expected, name).X;
    const double peak = (E - p.target.neutral.V).rowwise().norm().maxCoeff();
    ASSERT_GT(peak, 0.0);
    const Eigen::VectorXd d = (X - E).rowwise().norm() / peak;
    keysmith::testing::record("measured", "synthetic transfer '", name, "': difference to the known correspondence's mean ", 100 * d.mean(), "%, max ", 100 * d.maxCoeff(), "% of the largest displacement");
    RecordProperty("transfer_" + name + "_mean_percent", std::to_string(100 * d.mean()));
    EXPECT_LT(d.mean(), 0.03) << name;
    EXPECT_LT(d.maxCoeff(), 0.10) << name;
  }
}

// A part without a marker (an "eyeball" behind the face) gets no energy rows
// and no source points, and the pipeline keeps it exactly at rest.
TEST(CorrespondenceSynthetic, PartsWithoutMarkersStayAtRest) {
  SyntheticPair p = synthetic_pair();
  // An octahedron just behind the target's surface centre (the target faces -Z).
  const int base = p.target.vertex_count(), faces = p.target.triangle_count();
  const Eigen::Vector3d centre = p.warp(dome(0.3, 0.3)) + Eigen::Vector3d(0, 0, 0.005);
  const double r = 0.01;
  Eigen::MatrixXd V(base + 6, 3);
  V.topRows(base) = p.target.neutral.V;
  const Eigen::Vector3d axis[6] = {{r, 0, 0}, {-r, 0, 0}, {0, r, 0}, {0, -r, 0}, {0, 0, r}, {0, 0, -r}};
  for (int k = 0; k < 6; ++k) V.row(base + k) = (centre + axis[k]).transpose();
  Eigen::MatrixXi F(faces + 8, 3);
  F.topRows(faces) = p.target.neutral.F;
  const int tri[8][3] = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  for (int k = 0; k < 8; ++k) F.row(faces + k) << base + tri[k][0], base + tri[k][1], base + tri[k][2];
  p.target.neutral.V = V;
  p.target.neutral.F = F;

  const ks::CorrespondenceSolve solved = ks::solve_correspondence(p.source.neutral, p.target.neutral, p.markers, "m");
  const ks::Correspondence& c = solved.correspondence;
  EXPECT_EQ(solved.quality.target_pieces, 2);
  EXPECT_EQ(solved.quality.corresponded_pieces, 1);
  EXPECT_EQ(solved.quality.matched_triangles, faces);
  for (Eigen::Index r2 = 0; r2 < c.target_triangle.size(); ++r2) EXPECT_LT(c.target_triangle(r2), faces);
  EXPECT_EQ(c.vertex_weight.bottomRows(6).cwiseAbs().maxCoeff(), 0.0);

  auto backend = ks::make_reference_backend();
  const ks::JobResult result = ks::run_transfer(p.source, "source", p.target, "target", {}, &c, *backend, {});
  ASSERT_EQ(result.failed_count(), 0);
  for (const ks::ShapeResult& s : result.shapes) {
    EXPECT_EQ(s.X.bottomRows(6), V.bottomRows(6)) << s.name;
    EXPECT_GT((s.X.topRows(base) - V.topRows(base)).cwiseAbs().maxCoeff(), 1e-3) << s.name;  // the face moves
  }
}

TEST(CorrespondenceCache, SavesLoadsAndRecomputesForAnotherPair) {
  const SyntheticPair p = synthetic_pair();
  const std::string path =
      (fs::temp_directory_path() / ("keysmith_corr_cache_" + std::to_string(::getpid()) + ".txt")).string();
  fs::remove(path);
  const ks::ResolvedCorrespondence first =
      ks::load_or_solve_correspondence(path, p.source.neutral, p.target.neutral, p.markers, "m");
  EXPECT_FALSE(first.loaded);
  ASSERT_TRUE(fs::exists(path));
  const ks::ResolvedCorrespondence second =
      ks::load_or_solve_correspondence(path, p.source.neutral, p.target.neutral, p.markers, "m");
  EXPECT_TRUE(second.loaded);
  EXPECT_EQ(second.note, "correspondence: loaded from " + path);
  // Exactly what was computed, bit for bit.
  const ks::Correspondence &a = first.correspondence, &b = second.correspondence;
  EXPECT_EQ(a.kind, b.kind);
  EXPECT_EQ(a.scale, b.scale);
  EXPECT_EQ(a.rotation, b.rotation);
  EXPECT_EQ(a.translation, b.translation);
  EXPECT_EQ(a.source_triangle, b.source_triangle);
  EXPECT_EQ(a.target_triangle, b.target_triangle);
  EXPECT_EQ(a.vertex_source, b.vertex_source);
  EXPECT_EQ(a.vertex_weight, b.vertex_weight);
  EXPECT_EQ(first.quality.residual_mean, second.quality.residual_mean);
  EXPECT_EQ(first.quality.matched_triangles, second.quality.matched_triangles);

  // Other markers (or another pair, or other settings): not reused.
  std::vector<ks::Marker> fewer(p.markers.begin(), p.markers.end() - 1);
  std::string why;
  EXPECT_FALSE(
      ks::load_correspondence(path, ks::correspondence_key(p.source.neutral, p.target.neutral, fewer, {}), &why));
  EXPECT_NE(why.find("another pair"), std::string::npos) << why;
  ks::CorrespondenceOptions other;
  other.max_distance = 0.03;
  EXPECT_FALSE(
      ks::load_correspondence(path, ks::correspondence_key(p.source.neutral, p.target.neutral, p.markers, other)));
  const ks::ResolvedCorrespondence again =
      ks::load_or_solve_correspondence(path, p.source.neutral, p.target.neutral, fewer, "m");
  EXPECT_FALSE(again.loaded);
  EXPECT_NE(again.note.find("saved to " + path), std::string::npos);

  // A damaged file for this key is an error naming the file and line.
  std::string text;
  {
    std::ifstream in(path);
    text.assign(std::istreambuf_iterator<char>(in), {});
  }
  text.resize(text.size() / 2);
  std::ofstream(path) << text;
  try {
    ks::load_or_solve_correspondence(path, p.source.neutral, p.target.neutral, fewer, "m");
    ADD_FAILURE() << "a truncated file was accepted";
  } catch (const ks::InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(path + ": line ", 0), 0u) << e.what();
  }
  fs::remove(path);
}

// MakeHuman head -> ICT face (61 markers): every target triangle matched, the
// residual and time reported, and plain transfer through the correspondence
// scored on held-out expressions (the protocol of EVALUATION.md: every
// pair of pairs_makehuman_head_to_ict.tsv but the five training shapes).
TEST(CorrespondenceRealData, MakeHumanToIctFace) {
  REQUIRE_DATA();
  const ks::testing::MakeHumanToIctFace pair;
  const std::string &source_path = pair.source_path, &target_path = pair.target_path, &pairs_path = pair.pairs_path;
  const ks::BlendshapeSet &source = pair.source, &target = pair.target;
  const std::vector<ks::Marker>& markers = pair.markers;
  const ks::CorrespondenceSolve solved = ks::solve_correspondence(source.neutral, target.neutral, markers, "m");
  report("MakeHuman -> ict_face", solved.quality);
  EXPECT_EQ(solved.quality.matched_triangles, 13120);
  EXPECT_EQ(solved.quality.corresponded_triangles, 13120);
  EXPECT_LT(solved.quality.residual_p95, 0.05);

  const std::vector<ks::NamePair>& explicit_pairs = pair.pairs;
  const auto names = ks::match_names(source.names, target.names, explicit_pairs, pairs_path);
  auto backend = ks::make_reference_backend();
  const ks::JobResult result =
      ks::run_transfer(source, source_path, target, target_path, names, &solved.correspondence, *backend, {});
  ASSERT_EQ(result.failed_count(), 0);
  ks::EvaluateOptions eval;
  eval.exclude = {"jawOpen", "eyeBlink_L", "mouthSmile_L", "mouthPucker", "browInnerUp_L", "browInnerUp_R"};
  const ks::Evaluation e =
      ks::evaluate(ks::result_set(target, result), "result", target, target_path, explicit_pairs, eval);
  EXPECT_EQ(e.scored_count(), 46);
  keysmith::testing::record("measured", "MakeHuman -> ict_face plain transfer, held-out mean error ", e.mean_of_means(), "% of the diagonal over ", e.scored_count(), " shapes (bar: 0.591%)");
  RecordProperty("held_out_percent", std::to_string(e.mean_of_means()));
  EXPECT_LT(e.mean_of_means(), 0.7);
}

// MakeHuman head -> Godette (33 markers; metres, facing -Z, floating pieces).
TEST(CorrespondenceRealData, MakeHumanToGodette) {
  REQUIRE_DATA();
  const ks::BlendshapeSet source = ks::read_gltf(kData + "/makehuman/makehuman_head.glb");
  const ks::BlendshapeSet target = ks::read_gltf(kData + "/godette/godette_face.glb");
  const auto markers =
      ks::read_markers(kData + "/markers_makehuman_head_to_godette.txt", source.vertex_count(), target.vertex_count());
  const ks::CorrespondenceSolve solved = ks::solve_correspondence(source.neutral, target.neutral, markers, "m");
  const ks::CorrespondenceQuality& q = solved.quality;
  report("MakeHuman -> godette_face", q);
  keysmith::testing::record("pieces", q.corresponded_pieces, " of ", q.target_pieces,
                            " pieces corresponded; similarity scale ", q.scale, ", rotation ", q.rotation_degrees,
                            " deg");
  EXPECT_NEAR(q.rotation_degrees, 180.0, 20.0);  // the turn from facing +Z to -Z
  EXPECT_NEAR(q.scale, 0.19, 0.02);              // decimetres to metres, chibi proportions
  EXPECT_EQ(q.matched_triangles, q.corresponded_triangles);
  EXPECT_GT(q.corresponded_triangles, 0);
}

// MakeHuman head -> ICT full head (69 markers, all on the skin): the eyeballs
// and teeth get no rows and no source points, and stay exactly at rest under
// jawOpen and a smile.
TEST(CorrespondenceRealData, MakeHumanToIctFullHeadLeavesPartsAtRest) {
  REQUIRE_DATA();
  const std::string source_path = kData + "/makehuman/makehuman_head.glb", target_path = kData + "/ict/ict.glb";
  const ks::BlendshapeSet source = ks::read_gltf(source_path), target = ks::read_gltf(target_path);
  const auto markers =
      ks::read_markers(kData + "/markers_makehuman_head_to_ict.txt", source.vertex_count(), target.vertex_count());
  const ks::CorrespondenceSolve solved = ks::solve_correspondence(source.neutral, target.neutral, markers, "m");
  report("MakeHuman -> ict (full head)", solved.quality);
  const ks::Correspondence& c = solved.correspondence;
  EXPECT_EQ(solved.quality.matched_triangles, solved.quality.corresponded_triangles);
  const auto is_part = [](int v) { return (v >= 21451 && v <= 24590) || (v >= 17039 && v <= 21450); };
  int part_rows = 0;
  for (Eigen::Index r = 0; r < c.target_triangle.size(); ++r)
    for (int k = 0; k < 3; ++k) part_rows += is_part(target.neutral.F(c.target_triangle(r), k));
  EXPECT_EQ(part_rows, 0);
  for (int v = 17039; v <= 24590; ++v) ASSERT_EQ(c.vertex_weight.row(v).cwiseAbs().sum(), 0.0) << v;

  ks::JobOptions options;
  options.only = {"jawOpen", "mouthSmileLeft"};
  auto backend = ks::make_reference_backend();
  const ks::JobResult result = ks::run_transfer(source, source_path, target, target_path, {}, &c, *backend, options);
  ASSERT_EQ(result.failed_count(), 0);
  ASSERT_EQ(result.shapes.size(), 2u);
  for (const ks::ShapeResult& s : result.shapes) {
    double moved = 0;
    for (int v = 17039; v <= 24590; ++v) moved = std::max(moved, (s.X.row(v) - target.neutral.V.row(v)).norm());
    EXPECT_EQ(moved, 0.0) << s.name;
    EXPECT_GT((s.X.topRows(11248) - target.neutral.V.topRows(11248)).rowwise().norm().maxCoeff(), 0.1) << s.name;
  }
}

// The round trip guard: a target exported again flat-shaded, every triangle
// corner its own vertex in triangle order (Blender's default export of a mesh
// without normals), keeps its vertex count above every marker index, so the
// old markers still read; they now name other points of the face, and the
// solve refuses them instead of fitting the wrong vertices. One swapped pair
// on the right mesh is only a warning.
TEST(CorrespondenceSynthetic, MarkersOfRenumberedVerticesAreRefused) {
  const SyntheticPair p = synthetic_pair();
  ks::Mesh split;
  split.V.resize(3 * p.target.neutral.F.rows(), 3);
  split.F.resize(p.target.neutral.F.rows(), 3);
  for (Eigen::Index t = 0; t < split.F.rows(); ++t)
    for (int c = 0; c < 3; ++c) {
      split.V.row(3 * t + c) = p.target.neutral.V.row(p.target.neutral.F(t, c));
      split.F(t, c) = static_cast<int>(3 * t + c);
    }
  for (const ks::Marker& m : p.markers) ASSERT_LT(m.target_vertex, split.V.rows());
  const std::string message =
      ks::testing::error_of([&] { ks::solve_correspondence(p.source.neutral, split, p.markers, "m.txt"); });
  EXPECT_EQ(message.rfind("m.txt: the markers do not fit these meshes", 0), 0u) << message;
  EXPECT_NE(message.find("renumbered"), std::string::npos) << message;

  std::vector<ks::Marker> swapped = p.markers;
  std::swap(swapped[0].target_vertex, swapped[8].target_vertex);  // opposite corners
  const ks::CorrespondenceSolve solved = ks::solve_correspondence(p.source.neutral, p.target.neutral, swapped, "m.txt");
  EXPECT_FALSE(solved.quality.warnings.empty());
}

// The spike character (EVALUATION.md, "Spikes"): ICT's face onto its own full
// head, whose neck, scalp and mouth socket the face-only source lacks. Target
// triangles far from the fitted source keep their rest shape (the default),
// instead of copying the face's rim and lips: the neck no longer stretches
// under jawOpen. Scored against ICT's own full-head shapes, all 57.
TEST(CorrespondenceRealData, IctFaceOntoItsFullHeadKeepsWhatTheSourceLacksAtRest) {
  REQUIRE_DATA();
  const std::string source_path = kData + "/ict/ict_face.glb", target_path = kData + "/ict/ict.glb";
  const ks::BlendshapeSet source = ks::read_gltf(source_path), target = ks::read_gltf(target_path);
  const auto markers = ks::read_markers(std::string(KEYSMITH_SOURCE_DIR) + "/scripts/markers_ict_face_to_head.txt",
                                        source.vertex_count(), target.vertex_count());
  const std::string path = (fs::temp_directory_path() / "keysmith_keep_rest.corr").string();
  fs::remove(path);
  const ks::ResolvedCorrespondence kept =
      ks::load_or_solve_correspondence(path, source.neutral, target.neutral, markers, "m");
  ks::CorrespondenceOptions copying;
  copying.keep_rest_distance = 0;
  const ks::CorrespondenceSolve copied =
      ks::solve_correspondence(source.neutral, target.neutral, markers, "m", copying);
  EXPECT_GT(kept.quality.kept_rest_triangles, 1000);
  EXPECT_EQ(copied.quality.kept_rest_triangles, 0);
  EXPECT_EQ(kept.quality.matched_triangles, kept.quality.corresponded_triangles);  // every triangle has a row
  const Eigen::Index keep_rows = (kept.correspondence.source_triangle.array() == ks::Correspondence::kKeepRest).count();
  EXPECT_EQ(keep_rows, kept.quality.kept_rest_triangles);  // one row each, and no other row onto them

  // The saved file gives the same rows back.
  const ks::ResolvedCorrespondence again =
      ks::load_or_solve_correspondence(path, source.neutral, target.neutral, markers, "m");
  EXPECT_TRUE(again.loaded) << again.note;
  EXPECT_EQ(again.correspondence.source_triangle, kept.correspondence.source_triangle);
  EXPECT_EQ(again.correspondence.target_triangle, kept.correspondence.target_triangle);
  fs::remove(path);

  const auto names = ks::match_names(source.names, target.names, std::nullopt);
  auto backend = ks::make_cpu_backend();
  auto score = [&](const ks::Correspondence& c) {
    const ks::JobResult r = ks::run_transfer(source, source_path, target, target_path, names, &c, *backend, {});
    return ks::evaluate(ks::result_set(target, r), "result", target, target_path, std::nullopt, {});
  };
  const ks::Evaluation with = score(kept.correspondence), without = score(copied.correspondence);
  keysmith::testing::record("measured", "ICT face -> full head, plain transfer: mean ", with.mean_of_means(), "% (copying: ", without.mean_of_means(), "%), worst vertex ", with.worst_vertex(), "% (", without.worst_vertex(), "%), shapes with vertices over 3% ", with.far_shape_count(), " (", without.far_shape_count(), ")");
  EXPECT_LT(with.mean_of_means(), 0.8 * without.mean_of_means());
  EXPECT_LT(with.worst_vertex(), 0.75 * without.worst_vertex());
  EXPECT_LT(2 * with.far_shape_count(), without.far_shape_count());
}
