// The whole method on generated scenes (docs/method.md §1-§5): transfer between
// copies of one mesh, training shapes coming back, a known per-region style
// learned from examples, translation anchoring and per-shape failure.
#include <gtest/gtest.h>

#include <cmath>

#include "compute/kernels.h"
#include "host/method/pipeline.h"
#include "tests/support/synthetic_face.h"

namespace ks = keysmith;
using ks::testing::bump;

namespace {

// The source: the dome grid with five expressions of upper (y > 0) and lower
// (y < 0) bumps; "mixed" takes brows' motion from "upper_a" and the mouth's
// from "lower_b"'s partner, region by region.
ks::BlendshapeSet make_source(int n) {
  ks::BlendshapeSet s;
  s.neutral = ks::testing::dome_grid(n);
  const Eigen::MatrixXd& V = s.neutral.V;
  const Eigen::MatrixXd up_a = bump(V, 0.0, 0.55, 0.3, {0.0, 0.12, 0.05});
  const Eigen::MatrixXd up_b = bump(V, 0.3, 0.5, 0.3, {0.10, 0.0, -0.04});
  const Eigen::MatrixXd lo_a = bump(V, 0.0, -0.55, 0.3, {0.0, -0.10, 0.06});
  const Eigen::MatrixXd lo_b = bump(V, -0.3, -0.5, 0.3, {0.09, 0.03, 0.0});
  auto add = [&](const std::string& name, const Eigen::MatrixXd& D) {
    s.names.push_back(name);
    s.shapes.push_back(V + D);
  };
  add("exprA", up_a + lo_a);         // training
  add("exprB", up_b + lo_b);         // training
  add("exprC", 0.5 * up_a + up_b);   // training, upper only
  add("mixed", up_a + lo_b);         // held out: exprA above, exprB below
  add("mixed2", up_b + 0.6 * lo_a);  // held out
  return s;
}

// Known per-region style: the artist's displacement is a fixed linear map of
// the plain transfer's displacement, one map above y = 0, another below.
Eigen::MatrixXd apply_style(const Eigen::MatrixXd& T0, const Eigen::MatrixXd& transferred) {
  Eigen::Matrix3d upper, lower;
  upper << 1.0, 0.0, 0.0, 0.0, 1.8, 0.0, 0.0, 0.3, 1.0;
  lower << 0.6, 0.0, 0.0, 0.0, 0.5, 0.4, 0.0, 0.0, 1.6;
  Eigen::MatrixXd out = T0;
  for (Eigen::Index v = 0; v < T0.rows(); ++v) {
    const Eigen::Vector3d d = (transferred.row(v) - T0.row(v)).transpose();
    out.row(v) += ((T0(v, 1) > 0 ? upper : lower) * d).transpose();
  }
  return out;
}

double mean_error(const Eigen::MatrixXd& X, const Eigen::MatrixXd& truth) {
  return (X - truth).rowwise().norm().mean();
}

const ks::ShapeResult& find(const ks::JobResult& r, const std::string& name) {
  for (const auto& s : r.shapes)
    if (s.name == name) return s;
  throw std::runtime_error("no result " + name);
}

ks::Regions upper_lower_regions(const ks::Mesh& target) {
  ks::Regions regions;
  regions.count = 2;
  regions.source = "upper/lower halves";
  regions.triangle_region.resize(target.F.rows());
  for (Eigen::Index i = 0; i < target.F.rows(); ++i) {
    double y = 0;
    for (int c = 0; c < 3; ++c) y += target.V(target.F(i, c), 1) / 3;
    regions.triangle_region(i) = y > 0 ? 0 : 1;
  }
  return regions;
}

// The target of other proportions whose artist made exprA, exprB and exprC in
// the known style, and the plain transfer of every source expression onto it.
std::pair<ks::BlendshapeSet, ks::JobResult> styled_scene(const ks::BlendshapeSet& source, ks::KernelBackend& backend) {
  ks::BlendshapeSet target;
  target.neutral = ks::testing::proportioned_target(source.neutral);
  ks::JobResult plain = ks::run_transfer(source, "s", target, "t", {}, nullptr, backend, {});
  for (const std::string name : {"exprA", "exprB", "exprC"}) {
    target.names.push_back(name);
    target.shapes.push_back(apply_style(target.neutral.V, find(plain, name).X));
  }
  return {std::move(target), std::move(plain)};
}

std::vector<ks::NamePair> same_names(const std::vector<std::string>& names) {
  std::vector<ks::NamePair> pairs;
  for (const auto& n : names) pairs.push_back({n, {n}});
  return pairs;
}

}  // namespace

TEST(Pipeline, TransferBetweenCopiesReproducesSource) {
  const ks::BlendshapeSet source = make_source(25);
  ks::BlendshapeSet target;
  target.neutral = source.neutral;
  auto backend = ks::make_reference_backend();
  const ks::JobResult r = ks::run_transfer(source, "source", target, "target", {}, nullptr, *backend, {});
  ASSERT_EQ(r.shapes.size(), source.shapes.size());
  for (size_t k = 0; k < r.shapes.size(); ++k) {
    const double moved = (source.shapes[k] - source.neutral.V).cwiseAbs().maxCoeff();
    EXPECT_LT((r.shapes[k].X - source.shapes[k]).cwiseAbs().maxCoeff(), 1e-8 * moved) << r.shapes[k].name;
    EXPECT_LT(r.shapes[k].solve_residual, 1e-8);
  }
}

TEST(Pipeline, TransferKeepsEachShapesPlaceIncludingAGlobalOffset) {
  // A source expression that also moves the whole face by a constant offset
  // (as scan-made shapes do slightly) comes back with that offset: the anchor
  // follows the source's own displacement rather than pinning a vertex.
  ks::BlendshapeSet source = make_source(15);
  source.shapes[0].rowwise() += Eigen::RowVector3d(0.01, -0.02, 0.005);
  ks::BlendshapeSet target;
  target.neutral = source.neutral;
  auto backend = ks::make_reference_backend();
  const ks::JobResult r = ks::run_transfer(source, "source", target, "target", {}, nullptr, *backend, {});
  EXPECT_LT((r.shapes[0].X - source.shapes[0]).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(Pipeline, TrainingExpressionsComeBackExactly) {
  const ks::BlendshapeSet source = make_source(21);
  ks::BlendshapeSet target;
  target.neutral = ks::testing::proportioned_target(source.neutral);
  auto backend = ks::make_reference_backend();
  // Artist shapes: the styled transfer, plus a small offset of every vertex as
  // a scan-made shape would have.
  const ks::JobResult plain = ks::run_transfer(source, "s", target, "t", {}, nullptr, *backend, {});
  for (const std::string name : {"exprA", "exprB", "exprC"}) {
    target.names.push_back(name);
    Eigen::MatrixXd t = apply_style(target.neutral.V, find(plain, name).X);
    t.rowwise() += Eigen::RowVector3d(0.001, 0.0, -0.002);
    target.shapes.push_back(t);
  }
  const ks::Regions regions_ul = upper_lower_regions(target.neutral);
  for (const ks::Correction correction : {ks::Correction::amplitude, ks::Correction::mapping, ks::Correction::both}) {
    ks::JobOptions options;
    options.correction = correction;
    const ks::JobResult r =
        ks::run_retarget(source, "s", target, "t", same_names(target.names), &regions_ul, nullptr, *backend, options);
    EXPECT_EQ(r.example_names, (std::vector<std::string>{"exprA", "exprB", "exprC"}));
    for (size_t m = 0; m < target.names.size(); ++m) {
      const auto& shape = find(r, target.names[m]);
      EXPECT_TRUE(shape.training);
      // The mapping chain gives the example back (f_M applied to s_M); the
      // amplitude alone runs no chain to check.
      if (ks::uses_mapping(correction))
        EXPECT_LT(shape.training_error, 1e-6) << target.names[m];
      else
        EXPECT_TRUE(std::isnan(shape.training_error)) << target.names[m];
      EXPECT_EQ(shape.X, target.shapes[m]) << ks::to_string(correction);  // written as the artist made it
    }
  }
}

// A character that moves half as far as its source: the examples are half
// the plain transfer, and so is every other shape of the truth. The
// amplitude learns it where the examples move (shrunk toward plain
// transfer's amplitude where they move little); the mappings cannot: a
// per-triangle rotation and stretch blended per region is no scale of the
// displacement.
TEST(Pipeline, TheAmplitudeLearnsHowFarTheCharacterMoves) {
  const ks::BlendshapeSet source = make_source(21);
  ks::BlendshapeSet target;
  target.neutral = ks::testing::proportioned_target(source.neutral);
  auto backend = ks::make_reference_backend();
  const ks::JobResult plain = ks::run_transfer(source, "s", target, "t", {}, nullptr, *backend, {});
  const auto half = [&](const std::string& name) {
    return Eigen::MatrixXd(target.neutral.V + 0.5 * (find(plain, name).X - target.neutral.V));
  };
  for (const std::string name : {"exprA", "exprB", "exprC"}) {
    target.names.push_back(name);
    target.shapes.push_back(half(name));
  }
  const ks::JobResult r =
      ks::run_retarget(source, "s", target, "t", same_names(target.names), nullptr, nullptr, *backend, {});
  for (const std::string name : {"mixed", "mixed2"}) {
    const double transfer_error = mean_error(find(plain, name).X, half(name));
    const double retarget_error = mean_error(find(r, name).X, half(name));
    EXPECT_LT(retarget_error, 0.5 * transfer_error)
        << name << ": retarget " << retarget_error << ", transfer " << transfer_error;
  }
}

TEST(Pipeline, RetargetLearnsAPerRegionStyle) {
  const ks::BlendshapeSet source = make_source(31);
  auto backend = ks::make_reference_backend();
  const auto [target, plain] = styled_scene(source, *backend);
  const ks::Regions regions = upper_lower_regions(target.neutral);
  // The region weights alone first (the paper's blend): the style is exactly
  // one example per region, which they can reproduce.
  for (auto solve : {ks::WeightSolve::bounded, ks::WeightSolve::clamped}) {
    ks::JobOptions options;
    options.correction = ks::Correction::mapping;
    options.weight_solve = solve;
    options.pose_space_share = 0;
    options.soft_border = 0;  // the style changes sharply at y = 0: hard borders fit it
    const ks::JobResult r =
        ks::run_retarget(source, "s", target, "t", same_names(target.names), &regions, nullptr, *backend, options);
    // "mixed" mixes training expressions region by region: the method's case.
    const Eigen::MatrixXd truth = apply_style(target.neutral.V, find(plain, "mixed").X);
    const double transfer_error = mean_error(find(plain, "mixed").X, truth);
    const double retarget_error = mean_error(find(r, "mixed").X, truth);
    EXPECT_LT(retarget_error, 0.25 * transfer_error)
        << ks::to_string(solve) << ": retarget " << retarget_error << ", transfer " << transfer_error;
    // "mixed2" also scales one part (0.6 of exprA's mouth), which the
    // log/slerp blend reproduces only to first order; the bounded solve still
    // beats plain transfer there, while the clamped one picks exprC for exprB's
    // brow motion once it clamps a negative weight (measured: bounded 0.0017,
    // clamped 0.0049, transfer 0.0045), which is why bounded is the default.
    if (solve == ks::WeightSolve::bounded) {
      const Eigen::MatrixXd truth2 = apply_style(target.neutral.V, find(plain, "mixed2").X);
      EXPECT_LT(mean_error(find(r, "mixed2").X, truth2), 0.5 * mean_error(find(plain, "mixed2").X, truth2));
    }
    // "mixed" is exprA above and exprB below: the weights say so.
    const auto& w = find(r, "mixed").weights;
    EXPECT_NEAR(w(0, 0), 1.0, 0.05);
    EXPECT_NEAR(w(1, 1), 1.0, 0.05);
  }
  // Pose-space weights (the default share) give every triangle some of each
  // example that deforms it alike, here all three at these small motions:
  // they blur a style that is exactly one example per region (measured: 0.39
  // of plain transfer's error; the region weights alone are held under 0.25
  // above), and stay well below plain transfer.
  {
    ks::JobOptions options;
    options.correction = ks::Correction::mapping;
    options.soft_border = 0;
    const ks::JobResult r =
        ks::run_retarget(source, "s", target, "t", same_names(target.names), &regions, nullptr, *backend, options);
    const Eigen::MatrixXd truth = apply_style(target.neutral.V, find(plain, "mixed").X);
    EXPECT_LT(mean_error(find(r, "mixed").X, truth), 0.5 * mean_error(find(plain, "mixed").X, truth));
  }
  // Soft borders blur the style's sharp change at y = 0 over the band, so
  // they do less well here than hard ones, but stay well below plain transfer.
  for (double soft : {0.05, 0.3}) {
    ks::JobOptions options;
    options.correction = ks::Correction::mapping;
    options.pose_space_share = 0;
    options.soft_border = soft;
    const ks::JobResult r =
        ks::run_retarget(source, "s", target, "t", same_names(target.names), &regions, nullptr, *backend, options);
    const Eigen::MatrixXd truth = apply_style(target.neutral.V, find(plain, "mixed").X);
    EXPECT_LT(mean_error(find(r, "mixed").X, truth), 0.75 * mean_error(find(plain, "mixed").X, truth)) << soft;
  }
}

TEST(Pipeline, AShapeUnlikeEveryExampleIsReportedFarFromThem) {
  ks::BlendshapeSet source = make_source(21);
  // A cheek pushed straight out: the examples move the lower half sideways
  // and vertically, nothing like it.
  source.names.push_back("cheekOut");
  source.shapes.push_back(source.neutral.V + bump(source.neutral.V, 0.55, -0.3, 0.2, {0.0, 0.0, 0.12}));
  auto backend = ks::make_reference_backend();
  const auto [target, plain] = styled_scene(source, *backend);
  const ks::Regions regions = upper_lower_regions(target.neutral);
  std::vector<ks::NamePair> names = same_names(target.names);
  const ks::JobResult r = ks::run_retarget(source, "s", target, "t", names, &regions, nullptr, *backend, {});
  // All of cheekOut's motion is in the lower region, where no blend of the
  // examples explains it; "mixed" is exprA above and exprB below, explained.
  const auto& far = find(r, "cheekOut");
  EXPECT_GT(far.fit_residual(1), 0.5);
  // (The bump's Gaussian tail reaches above y = 0 too, unexplained there as
  // well, so the upper region may be listed; the lower one must be.)
  EXPECT_NE(std::find(far.far_regions.begin(), far.far_regions.end(), 1), far.far_regions.end());
  EXPECT_GT(far.far_motion_share, 0.95);
  EXPECT_TRUE(find(r, "mixed").far_regions.empty());
  EXPECT_EQ(find(r, "mixed").far_motion_share, 0.0);
  const bool noted = std::any_of(r.notes.begin(), r.notes.end(), [](const std::string& n) {
    return n.rfind("far from every example", 0) == 0 && n.find("cheekOut") != std::string::npos &&
           n.find("mixed") == std::string::npos;
  });
  EXPECT_TRUE(noted);

  // With one region a shape's share is 0 or 1: the note counts and names the
  // far shapes, without shares.
  const ks::JobResult whole = ks::run_retarget(source, "s", target, "t", names, nullptr, nullptr, *backend, {});
  ASSERT_EQ(whole.region_count, 1);
  EXPECT_EQ(find(whole, "cheekOut").far_motion_share, 1.0);
  const auto note = std::find_if(whole.notes.begin(), whole.notes.end(),
                                 [](const std::string& n) { return n.rfind("far from every example", 0) == 0; });
  ASSERT_NE(note, whole.notes.end());
  const std::string listed = note->substr(note->find(" shapes: ") + 9);
  EXPECT_NE(listed.find("cheekOut"), std::string::npos) << *note;
  EXPECT_EQ(listed.find('%'), std::string::npos) << *note;
  EXPECT_NE(note->find(" of " + std::to_string(whole.shape_count) + " shapes: "), std::string::npos) << *note;
}

TEST(Pipeline, BatchSizeDoesNotChangeResults) {
  const ks::BlendshapeSet source = make_source(15);
  ks::BlendshapeSet target;
  target.neutral = ks::testing::proportioned_target(source.neutral);
  auto backend = ks::make_reference_backend();
  ks::JobOptions one, all;
  one.batch_size = 1;
  all.batch_size = 100;
  const auto a = ks::run_transfer(source, "s", target, "t", {}, nullptr, *backend, one);
  const auto b = ks::run_transfer(source, "s", target, "t", {}, nullptr, *backend, all);
  for (size_t k = 0; k < a.shapes.size(); ++k) EXPECT_EQ(a.shapes[k].X, b.shapes[k].X);
}

TEST(Pipeline, SeparatePiecesStayInPlace) {
  // Two copies of the face side by side, not connected (like eyes beside a
  // head): an expression that moves only the first leaves the second at rest,
  // although each piece has its own translation null space.
  const ks::Mesh one = ks::testing::dome_grid(11);
  ks::BlendshapeSet source;
  source.neutral.V.resize(2 * one.V.rows(), 3);
  source.neutral.V << one.V, one.V.rowwise() + Eigen::RowVector3d(3, 0, 0);
  source.neutral.F.resize(2 * one.F.rows(), 3);
  source.neutral.F << one.F, one.F.array() + static_cast<int>(one.V.rows());
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(source.neutral.V.rows(), 3);
  D.topRows(one.V.rows()) = bump(one.V, 0, 0, 0.4, {0, 0, 0.1});
  source.names = {"first"};
  source.shapes = {source.neutral.V + D};
  ks::BlendshapeSet target;
  target.neutral = source.neutral;
  target.neutral.V.col(2) *= 1.5;
  auto backend = ks::make_reference_backend();
  const auto r = ks::run_transfer(source, "s", target, "t", {}, nullptr, *backend, {});
  const Eigen::MatrixXd moved = r.shapes[0].X - target.neutral.V;
  EXPECT_LT(moved.bottomRows(one.V.rows()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_GT(moved.topRows(one.V.rows()).cwiseAbs().maxCoeff(), 0.05);
}

TEST(Pipeline, OneBadShapeDoesNotLoseTheOthers) {
  ks::BlendshapeSet source = make_source(11);
  // Coordinates so large that their gradients overflow to infinity.
  source.shapes[1] = source.neutral.V * 1e300;
  source.shapes[1].col(0) *= 1e10;
  ks::BlendshapeSet target;
  target.neutral = source.neutral;
  auto backend = ks::make_reference_backend();
  const auto r = ks::run_transfer(source, "s", target, "t", {}, nullptr, *backend, {});
  EXPECT_EQ(r.failed_count(), 1);
  EXPECT_EQ(r.shapes[1].status, ks::ShapeStatus::failed);
  EXPECT_FALSE(r.shapes[1].error.empty());
  EXPECT_EQ(r.shapes[0].status, ks::ShapeStatus::ok);
  EXPECT_EQ(ks::result_set(target, r).shape_count(), static_cast<int>(source.shapes.size()) - 1);
}
