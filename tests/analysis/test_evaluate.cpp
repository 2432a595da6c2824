// keysmith evaluate (host/analysis/evaluate.h) on constructed sets whose scores are
// known in closed form: a set against itself scores zero; a constant offset
// of length L on the moving vertices scores 100 L / diagonal; per-region means
// see only their region; a triangle turned over is counted; and the contact
// pairs of a two-strip "eyelid" lie across the slit and measure the gap a
// half-closed lid leaves.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include <unistd.h>

#include "host/analysis/evaluate.h"
#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "tests/support/cli_runner.h"
#include "tests/support/synthetic_face.h"

namespace ks = keysmith;
namespace fs = std::filesystem;

namespace {

// Scores are sums and ratios of a few hundred doubles: exact up to rounding.
constexpr double kRelative = 1e-9;
// Sets written to GLB hold float32 positions: ~1e-7 of the diagonal.
constexpr double kFloat = 1e-4;  // in % of the diagonal

ks::BlendshapeSet make_set(const ks::Mesh& neutral, const std::vector<std::string>& names,
                           const std::vector<Eigen::MatrixXd>& shapes) {
  ks::BlendshapeSet s;
  s.neutral = neutral;
  s.names = names;
  s.shapes = shapes;
  return s;
}

// Two flat strips in z = 0, `columns` vertices wide over x in [-1, 1] with
// rows at y = 0.1, 0.3, 0.5 (upper, vertices 0..3*columns-1) and y = -0.1,
// -0.3, -0.5 (lower), counter-clockwise seen from +z: the slit between them is
// 0.2 wide, the upper lid's edge row is row 0 and the lower's is row 3.
ks::Mesh eyelid_strips(int columns) {
  ks::Mesh m;
  const double rows_y[6] = {0.1, 0.3, 0.5, -0.1, -0.3, -0.5};
  m.V.resize(6 * columns, 3);
  for (int r = 0; r < 6; ++r)
    for (int i = 0; i < columns; ++i) m.V.row(r * columns + i) << -1.0 + 2.0 * i / (columns - 1), rows_y[r], 0.0;
  std::vector<Eigen::Vector3i> tris;
  auto strip = [&](int row0, int row1) {  // row1 above row0 in y
    for (int i = 0; i + 1 < columns; ++i) {
      const int a = row0 * columns + i, b = a + 1, c = row1 * columns + i + 1, d = row1 * columns + i;
      tris.emplace_back(a, b, c);
      tris.emplace_back(a, c, d);
    }
  };
  strip(0, 1);
  strip(1, 2);
  strip(4, 3);
  strip(5, 4);
  m.F.resize(static_cast<Eigen::Index>(tris.size()), 3);
  for (size_t t = 0; t < tris.size(); ++t) m.F.row(static_cast<Eigen::Index>(t)) = tris[t].transpose();
  return m;
}

// The upper strip moved down by `drop` (0.2 closes the slit exactly).
Eigen::MatrixXd drop_upper(const ks::Mesh& m, int columns, double drop) {
  Eigen::MatrixXd X = m.V;
  for (int v = 0; v < 3 * columns; ++v) X(v, 1) -= drop;
  return X;
}

// The eyelid set: a full blink, a sideways slide of the lower strip (moves but
// closes nothing) and a non-contact "smile".
ks::BlendshapeSet eyelid_set(int columns) {
  const ks::Mesh m = eyelid_strips(columns);
  Eigen::MatrixXd slide = m.V;
  for (int v = 3 * columns; v < 6 * columns; ++v) slide(v, 0) += 0.05;
  return make_set(m, {"eyeBlink_L", "eyeBlink_R", "smile"},
                  {drop_upper(m, columns, 0.2), slide, m.V + ks::testing::bump(m.V, 0, 0, 0.5, {0, 0, 0.1})});
}

const ks::ShapeScore& shape(const ks::Evaluation& e, const std::string& name) {
  for (const auto& s : e.shapes)
    if (s.name == name) return s;
  throw std::runtime_error("no score for " + name);
}

// A scratch folder of this process's own, so concurrent runs of the suite
// (two build folders) do not share files.
fs::path scratch(const std::string& name) {
  return fs::temp_directory_path() / ("keysmith_evaluate_" + name + "_" + std::to_string(::getpid()));
}

ks::Evaluation evaluate(const ks::BlendshapeSet& result, const ks::BlendshapeSet& reference,
                        const ks::EvaluateOptions& options = {}) {
  return ks::evaluate(result, "result.glb", reference, "reference.glb", std::nullopt, options);
}

}  // namespace

TEST(Evaluate, SetAgainstItselfScoresZero) {
  ks::BlendshapeSet set = eyelid_set(7);
  ASSERT_EQ(set.vertex_count(), 42);
  const ks::Evaluation e = evaluate(set, set);
  ASSERT_EQ(e.shapes.size(), 3u);
  for (const ks::ShapeScore& s : e.shapes) {
    EXPECT_GT(s.moving, 0) << s.name;
    EXPECT_EQ(s.mean, 0.0) << s.name;
    EXPECT_EQ(s.p95, 0.0) << s.name;
    EXPECT_EQ(s.max, 0.0) << s.name;
    EXPECT_EQ(s.flipped, s.reference_flipped) << s.name;
    if (s.contact && s.contact->measured) EXPECT_EQ(s.contact->gap(), 0.0) << s.name;
  }
  ASSERT_TRUE(shape(e, "eyeBlink_L").contact);
  EXPECT_TRUE(shape(e, "eyeBlink_L").contact->measured);
  EXPECT_TRUE(e.unmatched.empty());
}

TEST(Evaluate, ConstantOffsetOnMovingVerticesScoresItsLength) {
  const ks::Mesh m = ks::testing::dome_grid(9);
  const Eigen::MatrixXd truth = m.V + ks::testing::bump(m.V, 0.0, 0.0, 0.3, {0.0, 0.0, 0.1});
  const ks::BlendshapeSet reference = make_set(m, {"puff"}, {truth});
  const double diagonal = ks::bounding_box_diagonal(m.V);
  const ks::EvaluateOptions options;
  std::vector<int> moving;
  for (Eigen::Index v = 0; v < m.V.rows(); ++v)
    if ((truth.row(v) - m.V.row(v)).norm() > options.moving_threshold * diagonal) moving.push_back(static_cast<int>(v));
  ASSERT_GT(moving.size(), 4u);
  ASSERT_LT(moving.size(), static_cast<size_t>(m.V.rows()));  // a subset: the offset must not leak outside it

  const Eigen::RowVector3d c(0.003, -0.004, 0.012);  // length L = 0.013
  const double L = c.norm();
  Eigen::MatrixXd X = truth;
  for (int v : moving) X.row(v) += c;
  const ks::Evaluation e = evaluate(make_set(m, {"puff"}, {X}), reference, options);
  ASSERT_EQ(e.shapes.size(), 1u);
  const double expected = 100 * L / diagonal;
  EXPECT_EQ(e.shapes[0].moving, static_cast<int>(moving.size()));
  EXPECT_NEAR(e.shapes[0].mean, expected, kRelative * expected);
  EXPECT_NEAR(e.shapes[0].p95, expected, kRelative * expected);
  EXPECT_NEAR(e.shapes[0].max, expected, kRelative * expected);

  // Only the moving vertices with x > 0 displaced: the mean is L times their share.
  Eigen::MatrixXd Y = truth;
  int displaced = 0;
  for (int v : moving)
    if (m.V(v, 0) > 0) {
      Y.row(v) += c;
      ++displaced;
    }
  ASSERT_GT(displaced, 0);
  const ks::Evaluation f = evaluate(make_set(m, {"puff"}, {Y}), reference, options);
  const double share = 100 * L / diagonal * displaced / static_cast<double>(moving.size());
  EXPECT_EQ(f.shapes[0].moving, static_cast<int>(moving.size()));
  EXPECT_NEAR(f.shapes[0].mean, share, kRelative * share);
  EXPECT_NEAR(f.shapes[0].max, expected, kRelative * expected);
}

// Spikes: a vertex sent 5% of the diagonal off counts as far (over 3%), one
// sent 2% off does not, and the worst vertex names its shape.
TEST(Evaluate, FarVerticesAndTheWorstVertexShowSpikes) {
  const ks::Mesh m = ks::testing::dome_grid(9);
  const Eigen::MatrixXd truth = m.V + ks::testing::bump(m.V, 0.0, 0.0, 0.3, {0.0, 0.0, 0.1});
  const ks::BlendshapeSet reference = make_set(m, {"puff", "other"}, {truth, truth});
  const double diagonal = ks::bounding_box_diagonal(m.V);
  const int centre = 4 * 9 + 4;  // moves in the reference
  Eigen::MatrixXd spike = truth, near = truth;
  spike(centre, 2) += 0.05 * diagonal;
  near(centre, 2) += 0.02 * diagonal;
  const ks::Evaluation e = evaluate(make_set(m, {"puff", "other"}, {spike, near}), reference);
  ASSERT_EQ(e.shapes.size(), 2u);
  EXPECT_EQ(shape(e, "puff").far, 1);
  EXPECT_EQ(shape(e, "other").far, 0);
  EXPECT_NEAR(e.worst_vertex(), 5.0, 1e-9);
  EXPECT_EQ(e.worst_shape(), "puff");
  EXPECT_EQ(e.far_shape_count(), 1);
}

// Far vertices split by cure: where the result stays put and the artist moved
// a patch 6% of the diagonal, every far vertex is short (the motion is
// missing); where the result sends a vertex the artist held still 5% off, it
// is far but not short (an overshoot, the spike a solve makes).
TEST(Evaluate, FarVerticesShortOfTheArtistsMotionAreToldFromOvershoot) {
  const ks::Mesh m = ks::testing::dome_grid(9);
  const double diagonal = ks::bounding_box_diagonal(m.V);
  const Eigen::MatrixXd truth = m.V + ks::testing::bump(m.V, 0.0, 0.0, 0.3, {0.0, 0.0, 0.06 * diagonal});
  const ks::BlendshapeSet reference = make_set(m, {"missing", "overshoot"}, {truth, truth});
  Eigen::MatrixXd overshoot = truth;
  const int corner = 0;  // outside the bump: the reference holds it still
  ASSERT_LT((truth.row(corner) - m.V.row(corner)).norm(), 1e-3 * diagonal);
  overshoot(corner, 2) += 0.05 * diagonal;
  const ks::Evaluation e = evaluate(make_set(m, {"missing", "overshoot"}, {m.V, overshoot}), reference);
  const ks::ShapeScore& missing = shape(e, "missing");
  int expected_far = 0;  // the reference's displacement is the flat result's error
  for (Eigen::Index v = 0; v < m.V.rows(); ++v)
    if ((truth.row(v) - m.V.row(v)).norm() > 0.03 * diagonal) ++expected_far;
  ASSERT_GT(expected_far, 0);
  EXPECT_EQ(missing.far, expected_far);
  EXPECT_EQ(missing.far_short, expected_far);
  EXPECT_EQ(shape(e, "overshoot").far, 1);
  EXPECT_EQ(shape(e, "overshoot").far_short, 0);
  EXPECT_EQ(e.far_vertex_count(), expected_far + 1);
  EXPECT_EQ(e.far_short_count(), expected_far);
}

// Shapes worse than a baseline by more than a factor, the worst first;
// combinations and shapes the baseline lacks or scores 0 are not compared.
TEST(Evaluate, ShapesWorseThanTheBaselineAreListedWorstFirst) {
  auto score = [](const std::string& name, double mean, bool combination = false) {
    ks::ShapeScore s;
    s.name = name, s.mean = mean, s.combination = combination;
    return s;
  };
  ks::Evaluation result, baseline;
  result.shapes = {score("a", 1.05), score("b", 1.5), score("c", 1.2),
                   score("d", 1.0),  score("e", 2.0), score("a+b", 9.0, true)};
  baseline.shapes = {score("a", 1.0), score("b", 1.0), score("c", 1.0), score("e", 0.0), score("a+b", 1.0, true)};
  const auto worse = ks::shapes_worse_than(result, baseline, 1.1);
  ASSERT_EQ(worse.size(), 2u);
  EXPECT_EQ(worse[0].first, "b");
  EXPECT_DOUBLE_EQ(worse[0].second, 1.5);
  EXPECT_EQ(worse[1].first, "c");
  EXPECT_TRUE(ks::shapes_worse_than(result, baseline, 2.0).empty());
  // The same comparison on the mean where the reference moves: "d", equal on
  // the mean over moving vertices, is 30% worse where the artist moved.
  result.shapes[3].reference_moving_mean = 1.3;
  baseline.shapes.push_back(score("d", 1.0));
  baseline.shapes.back().reference_moving_mean = 1.0;
  const auto worse_where_moving = ks::shapes_worse_than(result, baseline, 1.1, &ks::ShapeScore::reference_moving_mean);
  ASSERT_EQ(worse_where_moving.size(), 1u);
  EXPECT_EQ(worse_where_moving[0].first, "d");
  EXPECT_DOUBLE_EQ(worse_where_moving[0].second, 1.3);
  EXPECT_TRUE(ks::shapes_worse_than(result, baseline, 1.1).size() == 2u);
}

// An artist's "puff" on a dome: a bump that moves part of the grid and
// leaves the rest still (by the default moving threshold, 0.1%).
namespace {
struct Puff {
  ks::Mesh m = ks::testing::dome_grid(9);
  Eigen::MatrixXd truth = m.V + ks::testing::bump(m.V, 0.0, 0.0, 0.3, {0.0, 0.0, 0.1});
  ks::BlendshapeSet reference = make_set(m, {"puff"}, {truth});
  double threshold = 1e-3 * ks::bounding_box_diagonal(m.V);
  bool moves(Eigen::Index v) const { return (truth.row(v) - m.V.row(v)).norm() > threshold; }
  ks::Evaluation score(const Eigen::MatrixXd& X) const { return evaluate(make_set(m, {"puff"}, {X}), reference); }
};
}  // namespace

// The blind spot of the mean over moving vertices: a result whose still part
// slides by half the moving threshold scores the same mean as the exact
// result, and only the drift shows it (half the threshold, 0.05%).
TEST(Evaluate, DriftShowsAStillPartSlidingUnderTheThreshold) {
  const Puff p;
  Eigen::MatrixXd slid = p.truth;
  int still = 0;
  for (Eigen::Index v = 0; v < p.m.V.rows(); ++v)
    if (!p.moves(v)) slid(v, 0) += 0.5 * p.threshold, ++still;
  ASSERT_GT(still, 0);
  const ks::Evaluation exact = p.score(p.truth);
  const ks::Evaluation e = p.score(slid);
  EXPECT_EQ(shape(e, "puff").moving, shape(exact, "puff").moving);
  EXPECT_NEAR(shape(e, "puff").mean, shape(exact, "puff").mean, 1e-12);
  EXPECT_NEAR(shape(exact, "puff").drift, 0.0, 1e-12);
  EXPECT_NEAR(shape(e, "puff").drift, 0.05, 1e-9);
  EXPECT_NEAR(e.mean_drift(), 0.05, 1e-9);
}

// The other blind spot: a result that moves the still part by a little more
// than the threshold makes those vertices "moving", each with a small error,
// and pulls its mean over moving vertices below the 1% it is off wherever the
// artist moved. The mean over the vertices the reference moves keeps its set.
TEST(Evaluate, TheMeanWhereTheReferenceMovesIgnoresVerticesTheResultAdds) {
  const Puff p;
  // Off by 1% of the diagonal where the reference moves; the still part slid
  // by twice the threshold (0.2%).
  Eigen::MatrixXd off = p.truth;
  int still = 0;
  for (Eigen::Index v = 0; v < p.m.V.rows(); ++v) {
    off(v, 0) += p.moves(v) ? 10.0 * p.threshold : 2.0 * p.threshold;
    still += p.moves(v) ? 0 : 1;
  }
  ASSERT_GT(still, 0);
  ASSERT_LT(still, p.m.V.rows());
  const ks::Evaluation e = p.score(off);
  const ks::ShapeScore& s = shape(e, "puff");
  EXPECT_EQ(s.moving, p.m.V.rows());  // every vertex moves in the result
  EXPECT_LT(s.mean, 0.9);             // diluted by the still vertices' 0.2%
  EXPECT_NEAR(s.reference_moving_mean, 1.0, 1e-9);
  EXPECT_NEAR(s.drift, 0.2, 1e-9);
  EXPECT_NEAR(e.mean_of_reference_moving_means(), 1.0, 1e-9);
}

// Over all vertices: a result at half the artist's amplitude is 50% off in
// relative L2, its best scale is 2 and after it nothing is left; the
// artist's own shape is 0% at scale 1; a result that does not move is 100%
// off, at scale 1 (no motion to scale). The pooled error weighs each shape
// by its motion.
TEST(Evaluate, RelativeL2AndTheBestScaleSeparateAmplitudeFromPattern) {
  const Puff p;
  const Eigen::MatrixXd A = p.truth - p.m.V;
  const ks::ShapeScore half = shape(p.score(p.m.V + 0.5 * A), "puff");
  EXPECT_NEAR(half.relative_l2, 50.0, 1e-9);
  EXPECT_NEAR(half.best_scale, 2.0, 1e-12);
  EXPECT_NEAR(half.scaled_relative_l2, 0.0, 1e-9);
  const ks::ShapeScore exact = shape(p.score(p.truth), "puff");
  EXPECT_NEAR(exact.relative_l2, 0.0, 1e-12);
  EXPECT_NEAR(exact.best_scale, 1.0, 1e-12);
  const ks::ShapeScore still = shape(p.score(p.m.V), "puff");
  EXPECT_NEAR(still.relative_l2, 100.0, 1e-9);
  EXPECT_EQ(still.best_scale, 1.0);
  EXPECT_NEAR(still.scaled_relative_l2, 100.0, 1e-9);
  // Two shapes, one exact and one twice as far (and twice as large): pooled
  // sqrt((0 + (2|A|)^2 ... ) over their squared norms.
  const ks::BlendshapeSet reference = make_set(p.m, {"a", "b"}, {p.truth, p.m.V + 2.0 * A});
  const ks::Evaluation e = evaluate(make_set(p.m, {"a", "b"}, {p.truth, p.m.V}), reference);
  EXPECT_NEAR(e.mean_relative_l2(), 50.0, 1e-9);
  EXPECT_NEAR(e.pooled_relative_l2(), 100.0 * std::sqrt(4.0 / 5.0), 1e-9);
}

TEST(Evaluate, RegionMeansSeeOnlyTheirRegion) {
  const ks::Mesh m = ks::testing::dome_grid(9);
  ks::Regions regions;
  regions.count = 2;
  regions.source = "two halves";
  regions.triangle_region.resize(m.F.rows());
  std::vector<std::set<int>> member(static_cast<size_t>(m.V.rows()));
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const double cx = (m.V(m.F(f, 0), 0) + m.V(m.F(f, 1), 0) + m.V(m.F(f, 2), 0)) / 3;
    regions.triangle_region(f) = cx > 0 ? 1 : 0;
    for (int k = 0; k < 3; ++k) member[static_cast<size_t>(m.F(f, k))].insert(regions.triangle_region(f));
  }
  // Every vertex moves in the reference; the result is off by `c` only on the
  // vertices that belong to region 1 alone.
  const Eigen::MatrixXd truth = m.V.rowwise() + Eigen::RowVector3d(0, 0, 0.05);
  const Eigen::RowVector3d c(0.01, 0, 0);
  Eigen::MatrixXd X = truth;
  int in1 = 0, only1 = 0;
  for (Eigen::Index v = 0; v < m.V.rows(); ++v) {
    const auto& r = member[static_cast<size_t>(v)];
    in1 += static_cast<int>(r.count(1));
    if (r == std::set<int>{1}) {
      X.row(v) += c;
      ++only1;
    }
  }
  ASSERT_GT(only1, 0);
  ASSERT_GT(in1, only1);  // the border column belongs to both regions
  ks::EvaluateOptions options;
  options.regions = &regions;
  const ks::Evaluation e = evaluate(make_set(m, {"lift"}, {X}), make_set(m, {"lift"}, {truth}), options);
  const ks::ShapeScore& s = e.shapes.at(0);
  ASSERT_EQ(s.regions.size(), 2u);
  EXPECT_EQ(s.regions[0].region, 0);
  EXPECT_EQ(s.regions[0].mean, 0.0);
  EXPECT_EQ(s.regions[1].region, 1);
  EXPECT_EQ(s.regions[1].moving, in1);
  const double expected = 100 * c.norm() / e.diagonal * only1 / in1;
  EXPECT_NEAR(s.regions[1].mean, expected, kRelative * expected);
  ASSERT_EQ(e.regions.size(), 2u);
  EXPECT_EQ(e.regions[0].shapes, 1);
  EXPECT_EQ(e.regions[0].mean, 0.0);
  EXPECT_EQ(e.regions[1].shapes, 1);
  EXPECT_NEAR(e.regions[1].mean, expected, kRelative * expected);

  // Labels for another mesh are an input error naming their source.
  ks::Regions wrong = regions;
  wrong.triangle_region.resize(3);
  options.regions = &wrong;
  try {
    evaluate(make_set(m, {"lift"}, {X}), make_set(m, {"lift"}, {truth}), options);
    FAIL() << "no error for regions of another mesh";
  } catch (const ks::InputError& error) {
    EXPECT_NE(std::string(error.what()).find("two halves"), std::string::npos) << error.what();
  }
}

TEST(Evaluate, InvertedTriangleIsCountedFlipped) {
  // Three separate triangles in z = 0: the result swaps two corners of the
  // first (same plane, opposite winding), keeps the second, and collapses the
  // third to a point (degenerate: skipped, not counted).
  ks::Mesh m;
  m.V.resize(9, 3);
  m.V << 0, 0, 0, 1, 0, 0, 0, 1, 0,  //
      2, 0, 0, 3, 0, 0, 2, 1, 0,     //
      4, 0, 0, 5, 0, 0, 4, 1, 0;
  m.F.resize(3, 3);
  m.F << 0, 1, 2, 3, 4, 5, 6, 7, 8;
  Eigen::MatrixXd X = m.V;
  X.row(0) = m.V.row(1);
  X.row(1) = m.V.row(0);
  X.row(7) = X.row(8) = m.V.row(6);
  EXPECT_EQ(ks::flipped_triangles(m.V, X, m.F), 1);
  EXPECT_EQ(ks::flipped_triangles(m.V, m.V, m.F), 0);
  const Eigen::MatrixXd lifted = m.V.rowwise() + Eigen::RowVector3d(0, 0, 0.3);
  const ks::Evaluation e = evaluate(make_set(m, {"fold"}, {X}), make_set(m, {"fold"}, {lifted}));
  EXPECT_EQ(e.shapes.at(0).flipped, 1);
  EXPECT_EQ(e.shapes.at(0).reference_flipped, 0);
}

TEST(Evaluate, ContactPairsCrossTheSlitAndMeasureAHalfClosedLid) {
  const int columns = 7;
  const ks::BlendshapeSet reference = eyelid_set(columns);
  const double diagonal = ks::bounding_box_diagonal(reference.neutral.V);
  ASSERT_NEAR(diagonal, std::sqrt(5.0), 1e-12);

  // Only the upper lid's edge row closes onto the lower lid's edge row
  // (neutral 0.2 apart, then 0); every other row stays at least half as far
  // apart as before, below the 3x closing ratio.
  const ks::ContactPairs pairs = ks::find_contact_pairs(reference.neutral.V, reference.shapes[0], diagonal);
  ASSERT_EQ(pairs.size(), static_cast<size_t>(columns));
  std::set<int> as;
  for (const auto& [a, b] : pairs) {
    EXPECT_LT(a, columns) << "a on the upper lid's edge row";
    EXPECT_EQ(b, a + 3 * columns) << "b straight across the slit";
    as.insert(a);
  }
  EXPECT_EQ(as.size(), static_cast<size_t>(columns));
  // Wider lids: at most 24 pairs, distinct in a.
  const ks::BlendshapeSet wide = eyelid_set(30);
  const ks::ContactPairs many =
      ks::find_contact_pairs(wide.neutral.V, wide.shapes[0], ks::bounding_box_diagonal(wide.neutral.V));
  ASSERT_EQ(many.size(), 24u);
  std::set<int> many_as;
  for (const auto& p : many) many_as.insert(p[0]);
  EXPECT_EQ(many_as.size(), 24u);

  // A result that stops halfway leaves the lids 0.1 apart where the artist
  // closed them: gap 100 * 0.1 / diagonal.
  ks::BlendshapeSet result = reference;
  result.shapes[0] = drop_upper(reference.neutral, columns, 0.1);
  const ks::Evaluation e = evaluate(result, reference);
  const ks::ShapeScore& blink = shape(e, "eyeBlink_L");
  ASSERT_TRUE(blink.contact);
  EXPECT_EQ(blink.contact->kind, "blink");
  ASSERT_TRUE(blink.contact->measured);
  EXPECT_EQ(blink.contact->pairs, pairs);
  const double expected = 100 * 0.1 / diagonal;
  EXPECT_NEAR(blink.contact->result, expected, kRelative * expected);
  EXPECT_NEAR(blink.contact->reference, 0.0, 1e-12);
  EXPECT_NEAR(blink.contact->gap(), expected, kRelative * expected);
  // A "blink" that closes nothing reports no contact; a smile is no contact shape.
  ASSERT_TRUE(shape(e, "eyeBlink_R").contact);
  EXPECT_FALSE(shape(e, "eyeBlink_R").contact->measured);
  EXPECT_FALSE(shape(e, "smile").contact);

  // --blink-shapes replaces the choice by name.
  ks::EvaluateOptions only_smile;
  only_smile.blink_shapes = std::vector<std::string>{"smile"};
  const ks::Evaluation s = evaluate(result, reference, only_smile);
  EXPECT_FALSE(shape(s, "eyeBlink_L").contact);
  ASSERT_TRUE(shape(s, "smile").contact);
  EXPECT_EQ(shape(s, "smile").contact->kind, "blink");

  // Given pairs are used as given, and with contacts_only nothing else is measured.
  ks::EvaluateOptions given;
  given.contacts["eyeBlink_L"] = {{1, 1 + 3 * columns}};
  given.contacts["noSuchShape"] = {{0, 1}};
  given.contacts_only = true;
  const ks::Evaluation g = evaluate(result, reference, given);
  ASSERT_TRUE(shape(g, "eyeBlink_L").contact);
  EXPECT_EQ(shape(g, "eyeBlink_L").contact->pairs.size(), 1u);
  EXPECT_NEAR(shape(g, "eyeBlink_L").contact->gap(), expected, kRelative * expected);
  EXPECT_FALSE(shape(g, "eyeBlink_R").contact);
  EXPECT_EQ(g.unused_contacts, std::vector<std::string>{"noSuchShape"});
}

TEST(Evaluate, ContactShapeNames) {
  for (const char* name : {"eyeBlink_L", "EyeBlinkLeft", "blink_left", "BLINK"})
    EXPECT_TRUE(ks::is_blink_name(name)) << name;
  for (const char* name : {"mouthClose", "mouthPress_L", "MouthPressLeft", "PP", "mm", "M", "b", "p", "viseme_PP"})
    EXPECT_TRUE(ks::is_closing_name(name)) << name;
  for (const char* name : {"jawOpen", "mouthSmile_L", "ah", "pucker", "mouthPucker"}) {
    EXPECT_FALSE(ks::is_blink_name(name)) << name;
    EXPECT_FALSE(ks::is_closing_name(name)) << name;
  }
}

TEST(Evaluate, ContactsFile) {
  const fs::path dir = scratch("contacts");
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string good = (dir / "good.txt").string(), bad = (dir / "bad.txt").string(),
                    range = (dir / "range.txt").string();
  std::ofstream(good) << "# shape a b\neyeBlink_L\t0 21\n  eyeBlink_L 1   22  # second\n\nmouthClose 3 4\n";
  std::ofstream(bad) << "# header\neyeBlink_L 0 21\neyeBlink_L 5 x\n";
  std::ofstream(range) << "eyeBlink_L 0 42\n";
  const ks::ContactMap c = ks::read_contacts(good, 42);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.at("eyeBlink_L"), (ks::ContactPairs{{0, 21}, {1, 22}}));
  EXPECT_EQ(c.at("mouthClose"), (ks::ContactPairs{{3, 4}}));
  auto expect_error = [](const std::string& path, const std::string& what) {
    try {
      ks::read_contacts(path, 42);
      ADD_FAILURE() << "no error for " << path;
    } catch (const ks::InputError& error) {
      const std::string message = error.what();
      EXPECT_NE(message.find(path), std::string::npos) << message;
      EXPECT_NE(message.find(what), std::string::npos) << message;
    }
  };
  expect_error(bad, "line 3");
  expect_error(range, "line 1");
  expect_error((dir / "missing.txt").string(), "cannot open");
  fs::remove_all(dir);
}

// The command end to end: tables, JSON keys, and a bad --contacts line.
TEST(Evaluate, CommandWritesRegionsFlipsAndGaps) {
  const fs::path dir = scratch("cli");
  fs::remove_all(dir);
  fs::create_directories(dir);
  const int columns = 7;
  const ks::BlendshapeSet reference = eyelid_set(columns);
  ks::BlendshapeSet result = reference, baseline = reference;
  result.shapes[0] = drop_upper(reference.neutral, columns, 0.1);
  baseline.shapes[0] = drop_upper(reference.neutral, columns, 0.05);
  const std::string ref = (dir / "reference.glb").string(), out = (dir / "result.glb").string(),
                    base = (dir / "baseline.glb").string(), reg = (dir / "regions.txt").string(),
                    report = (dir / "report.json").string(), bad = (dir / "contacts.txt").string();
  ks::write_glb(reference, ref);
  ks::write_glb(result, out);
  ks::write_glb(baseline, base);
  {
    std::ofstream r(reg);  // upper strip region 0, lower strip region 1
    for (Eigen::Index f = 0; f < reference.neutral.F.rows(); ++f)
      r << (f < reference.neutral.F.rows() / 2 ? 0 : 1) << "\n";
  }
  const ks::testing::CliRun run =
      ks::testing::run_keysmith("evaluate --result " + out + " --reference " + ref + " --baseline " + base +
                                    " --regions " + reg + " --report " + report,
                                dir);
  ASSERT_EQ(run.code, 0) << run.err;
  EXPECT_NE(run.out.find("mean over shapes"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("flipped"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("per region"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("contact gaps"), std::string::npos) << run.out;
  const nlohmann::json j = nlohmann::json::parse(ks::testing::slurp(report));
  const double diagonal = std::sqrt(5.0);
  for (const char* side : {"result", "baseline"}) {
    const nlohmann::json& e = j.at(side);
    ASSERT_EQ(e.at("regions").size(), 2u) << side;
    EXPECT_TRUE(e.contains("far_vertices") && e.contains("far_vertices_short")) << side;
    const nlohmann::json* blink = nullptr;
    for (const auto& s : e.at("shapes")) {
      EXPECT_TRUE(s.contains("flipped") && s.contains("reference_flipped") && s.contains("regions")) << s.dump();
      EXPECT_TRUE(s.contains("mean_percent") && s.contains("p95_percent") && s.contains("max_percent")) << s.dump();
      EXPECT_TRUE(s.contains("far_vertices") && s.contains("far_vertices_short")) << s.dump();
      if (s.at("name") == "eyeBlink_L") blink = &s;
    }
    ASSERT_NE(blink, nullptr) << side;
    const nlohmann::json& c = blink->at("contact");
    EXPECT_EQ(c.at("pairs").size(), static_cast<size_t>(columns));
    EXPECT_EQ(c.at("pairs")[0].size(), 2u);
    const double drop_left = std::string(side) == "result" ? 0.1 : 0.15;
    EXPECT_NEAR(c.at("gap_percent").get<double>(), 100 * drop_left / diagonal, kFloat) << side;
    EXPECT_NEAR(c.at("result_distance_percent").get<double>() - c.at("reference_distance_percent").get<double>(),
                c.at("gap_percent").get<double>(), 1e-12);
  }
  EXPECT_EQ(j.at("result").at("shapes")[0].at("contact").at("pairs"),
            j.at("baseline").at("shapes")[0].at("contact").at("pairs"));

  std::ofstream(bad) << "eyeBlink_L 0 21\neyeBlink_L zero 21\n";
  const ks::testing::CliRun failed =
      ks::testing::run_keysmith("evaluate --result " + out + " --reference " + ref + " --contacts " + bad, dir);
  EXPECT_EQ(failed.code, 2) << failed.err;
  EXPECT_NE(failed.err.find(bad + ": line 2"), std::string::npos) << failed.err;
  fs::remove_all(dir);
}

TEST(Evaluate, CombinationsAddDisplacementsAndStayOutOfTheMean) {
  // jawOpen and a mouthClose corrective; the result's mouthClose is off by a
  // constant c everywhere, so jawOpen+mouthClose is off by c at every vertex.
  const ks::Mesh neutral = ks::testing::dome_grid(9);
  const Eigen::MatrixXd& V = neutral.V;
  const Eigen::MatrixXd jaw = ks::testing::bump(V, 0.0, -0.6, 0.4, {0.0, -0.2, 0.05});
  const Eigen::MatrixXd close = ks::testing::bump(V, 0.0, -0.3, 0.3, {0.0, 0.08, 0.0});
  const ks::BlendshapeSet reference = make_set(neutral, {"jawOpen", "mouthClose"}, {V + jaw, V + close});
  const Eigen::RowVector3d c(0.01, 0.02, -0.02);  // length 0.03, above the moving threshold everywhere
  Eigen::MatrixXd off = V + close;
  off.rowwise() += c;
  const ks::BlendshapeSet result = make_set(neutral, {"jawOpen", "mouthClose"}, {V + jaw, off});
  const double diagonal = ks::bounding_box_diagonal(V);

  const ks::Evaluation e = ks::evaluate(result, "r", reference, "ref", std::nullopt, {});
  ASSERT_EQ(e.shapes.size(), 3u);
  EXPECT_EQ(e.scored_count(), 2);
  const ks::ShapeScore& combo = e.shapes.back();
  EXPECT_EQ(combo.name, "jawOpen+mouthClose");
  EXPECT_TRUE(combo.combination);
  EXPECT_EQ(combo.moving, V.rows());
  EXPECT_NEAR(combo.mean, 100 * c.norm() / diagonal, kRelative * combo.mean);
  EXPECT_NEAR(combo.max, 100 * c.norm() / diagonal, kRelative * combo.max);
  // The mean over shapes is jawOpen's (0) and mouthClose's only.
  EXPECT_NEAR(e.mean_of_means(), e.shapes[1].mean / 2, 1e-12);
  // A closing shape by name: its contact gap is measured.
  EXPECT_TRUE(combo.contact.has_value());

  ks::EvaluateOptions none;
  none.combinations = std::vector<std::string>{};
  EXPECT_EQ(ks::evaluate(result, "r", reference, "ref", std::nullopt, none).shapes.size(), 2u);
  ks::EvaluateOptions missing;
  missing.combinations = std::vector<std::string>{"jawOpen+mouthRoll"};
  const ks::Evaluation m = ks::evaluate(result, "r", reference, "ref", std::nullopt, missing);
  EXPECT_EQ(m.shapes.size(), 2u);
  EXPECT_EQ(m.unmatched_combinations, std::vector<std::string>{"jawOpen+mouthRoll"});
}
