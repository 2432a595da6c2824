// The target's mirror map and mirrored examples: the plane of a symmetric mesh
// is recovered wherever the mesh is placed, a displacement moves to the other
// side reflected, an asymmetric mesh shows in the residual, and a one-sided
// example stands for its opposite-side expression in retarget.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "compute/kernels.h"
#include "host/io/pairs.h"
#include "host/method/mirror.h"
#include "host/method/pipeline.h"
#include "tests/support/synthetic_face.h"

namespace ks = keysmith;
using ks::testing::bump;

namespace {

// Symmetric across x = 0 only: the target's proportions bend y with x^2.
ks::Mesh symmetric_face(int n) { return ks::testing::proportioned_target(ks::testing::dome_grid(n)); }

}  // namespace

TEST(Mirror, RecoversThePlaneOfARotatedAndMovedFace) {
  ks::Mesh face = symmetric_face(21);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, 1.0, -0.4).normalized()).toRotationMatrix();
  const Eigen::Vector3d t(0.5, -2.0, 3.0);
  for (Eigen::Index v = 0; v < face.V.rows(); ++v) face.V.row(v) = (R * face.V.row(v).transpose() + t).transpose();
  const ks::MirrorMap map = ks::find_mirror_map(face.V, face.F);
  const Eigen::Vector3d expected = R.col(0);  // the image of the x axis
  const double sign = map.normal.dot(expected) > 0 ? 1.0 : -1.0;
  EXPECT_LT((sign * map.normal - expected).norm(), 1e-9);
  EXPECT_NEAR(sign * map.offset, expected.dot(t), 1e-9);
  // Vertex positions are exactly symmetric, so every reflected vertex lands on
  // a vertex (rounding only).
  EXPECT_LT(map.residual_max, 1e-9);
}

TEST(Mirror, MovesADisplacementToTheOtherSideReflected) {
  const ks::Mesh face = symmetric_face(25);
  const ks::MirrorMap map = ks::find_mirror_map(face.V, face.F);
  // A bump left of the plane, moving outwards, up and forwards.
  auto at = [&](double sx) {
    Eigen::MatrixXd D(face.V.rows(), 3);
    for (Eigen::Index v = 0; v < face.V.rows(); ++v) {
      const double q = (std::pow(face.V(v, 0) - sx * 0.5, 2) + std::pow(face.V(v, 1) - 0.2, 2)) / 0.09;
      D.row(v) = std::exp(-q) * Eigen::RowVector3d(sx * 0.1, 0.05, 0.02);
    }
    return D;
  };
  const Eigen::MatrixXd mirrored = map.mirror_displacement(at(+1), face.F);
  EXPECT_LT((mirrored - at(-1)).cwiseAbs().maxCoeff(), 1e-9);
  // Twice across the plane is the identity.
  EXPECT_LT((map.mirror_displacement(mirrored, face.F) - at(+1)).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(Mirror, AnAsymmetricFaceShowsInTheResidual) {
  ks::Mesh face = symmetric_face(25);
  // A cheek swelling on one side only, 5% of the width high, exactly zero
  // beyond its radius (a Gaussian's tails would touch every vertex a little).
  for (Eigen::Index v = 0; v < face.V.rows(); ++v) {
    const double q = (std::pow(face.V(v, 0) - 0.8, 2) + std::pow(face.V(v, 1), 2)) / 0.16;
    if (q < 1) face.V(v, 2) += 0.14 * (1 - q) * (1 - q);
  }
  const ks::MirrorMap map = ks::find_mirror_map(face.V, face.F);
  EXPECT_GT(map.residual_max, 0.01);
  // The plane is still x = 0, and far from the swelling (and its mirror
  // image) the face is still exactly symmetric.
  EXPECT_GT(std::abs(map.normal.x()), 1.0 - 1e-9);
  EXPECT_LT(map.residual(0), 1e-9);
}

TEST(Mirror, OppositeSideNamesKeepTheirSpelling) {
  EXPECT_EQ(ks::opposite_side_name("mouthSmileLeft"), "mouthSmileRight");
  EXPECT_EQ(ks::opposite_side_name("eyeBlinkRight"), "eyeBlinkLeft");
  EXPECT_EQ(ks::opposite_side_name("eyeBlink_L"), "eyeBlink_R");
  EXPECT_EQ(ks::opposite_side_name("browDown_r"), "browDown_l");
  EXPECT_EQ(ks::opposite_side_name("blink_left"), "blink_right");
  EXPECT_EQ(ks::opposite_side_name("Blink.RIGHT"), "Blink.LEFT");
  EXPECT_EQ(ks::opposite_side_name("jawLeft"), "jawRight");
  EXPECT_EQ(ks::opposite_side_name("jawOpen"), std::nullopt);
  EXPECT_EQ(ks::opposite_side_name("browInnerUp"), std::nullopt);
  EXPECT_EQ(ks::opposite_side_name("Left"), std::nullopt);
}

TEST(Mirror, AOneSidedExampleStandsForTheOtherSide) {
  // Source: a dome with a left and a right "smile" (mirror images) and a
  // two-sided "open". The artist sculpted smileLeft and open, in a style that
  // plain transfer does not give (larger, forwards); the artist's smileRight
  // would be the mirror image of smileLeft, and is what the result is scored
  // against.
  ks::BlendshapeSet source;
  source.neutral = ks::testing::dome_grid(21);
  const Eigen::MatrixXd& S0 = source.neutral.V;
  auto add = [&](ks::BlendshapeSet& set, const std::string& name, const Eigen::MatrixXd& D) {
    set.names.push_back(name);
    set.shapes.push_back(set.neutral.V + D);
  };
  add(source, "smileLeft", bump(S0, 0.45, -0.4, 0.3, {0.08, 0.06, 0.0}));
  add(source, "smileRight", bump(S0, -0.45, -0.4, 0.3, {-0.08, 0.06, 0.0}));
  add(source, "open", bump(S0, 0.0, -0.6, 0.35, {0.0, -0.1, 0.02}));
  ks::BlendshapeSet target;
  target.neutral = symmetric_face(21);
  const Eigen::MatrixXd& T0 = target.neutral.V;
  const Eigen::MatrixXd artist_left = bump(T0, 0.63, -0.32, 0.35, {0.13, 0.1, 0.06});
  add(target, "smileLeft", artist_left);
  add(target, "open", bump(T0, 0.0, -0.48, 0.4, {0.0, -0.12, 0.05}));
  const Eigen::MatrixXd artist_right = T0 + bump(T0, -0.63, -0.32, 0.35, {-0.13, 0.1, 0.06});

  std::vector<ks::NamePair> names;
  for (const auto& n : target.names) names.push_back({n, {n}});
  const ks::Regions one = ks::single_region(target.triangle_count());
  auto backend = ks::make_reference_backend();
  auto right_of = [&](bool mirror) {
    ks::JobOptions options;
    options.correction = ks::Correction::mapping;  // the chain, which reproduces the mirrored example
    options.mirror = mirror ? ks::MirrorUse::own_shape : ks::MirrorUse::off;
    const ks::JobResult r = ks::run_retarget(source, "s", target, "t", names, &one, nullptr, *backend, options);
    for (const auto& s : r.shapes)
      if (s.name == "smileRight") return std::pair{s, r};
    throw std::runtime_error("no smileRight");
  };
  const auto [mirrored, with] = right_of(true);
  const auto [blended, without] = right_of(false);
  EXPECT_EQ(mirrored.mirrored_from, "smileLeft");
  EXPECT_FALSE(mirrored.training);
  ASSERT_EQ(with.mirrored.size(), 1u);
  EXPECT_EQ(with.mirrored[0], (std::pair<std::string, std::string>{"smileLeft", "smileRight"}));
  EXPECT_LT(with.mirror_residual_p95, 1e-9);
  EXPECT_LT(mirrored.training_error, 1e-8);  // the chain reproduces the mirrored example too
  const double diagonal = ks::bounding_box_diagonal(T0);
  const double error_with = (mirrored.X - artist_right).rowwise().norm().maxCoeff() / diagonal;
  const double error_without = (blended.X - artist_right).rowwise().norm().maxCoeff() / diagonal;
  EXPECT_LT(error_with, 1e-9);
  EXPECT_GT(error_without, 0.01);  // without it, the right smile is a blend of unlike examples
  EXPECT_TRUE(blended.mirrored_from.empty());
  EXPECT_TRUE(without.mirrored.empty());
  // Used for its own shape only, the mirrored example leaves every other
  // shape's blend, and so its result, exactly as without it.
  ASSERT_EQ(with.shapes.size(), without.shapes.size());
  for (size_t k = 0; k < with.shapes.size(); ++k)
    if (with.shapes[k].name != "smileRight") EXPECT_EQ(with.shapes[k].X, without.shapes[k].X) << with.shapes[k].name;
}

TEST(Mirror, BlendedMirroredExampleJoinsOtherShapesBlends) {
  // A mixed expression of both smiles: with the mirrored smileRight in the
  // blend, its right half has an example that moves like it.
  ks::BlendshapeSet source;
  source.neutral = ks::testing::dome_grid(21);
  const Eigen::MatrixXd& S0 = source.neutral.V;
  const Eigen::MatrixXd left = bump(S0, 0.45, -0.4, 0.3, {0.08, 0.06, 0.0});
  const Eigen::MatrixXd right = bump(S0, -0.45, -0.4, 0.3, {-0.08, 0.06, 0.0});
  for (const auto& [name, D] : {std::pair{"smileLeft", left}, std::pair{"smileRight", right},
                                std::pair{"smileBoth", Eigen::MatrixXd(left + right)}}) {
    source.names.push_back(name);
    source.shapes.push_back(S0 + D);
  }
  ks::BlendshapeSet target;
  target.neutral = symmetric_face(21);
  const Eigen::MatrixXd& T0 = target.neutral.V;
  target.names.push_back("smileLeft");
  target.shapes.push_back(T0 + bump(T0, 0.63, -0.32, 0.35, {0.13, 0.1, 0.06}));
  std::vector<ks::NamePair> names = {{"smileLeft", {"smileLeft"}}};
  auto backend = ks::make_reference_backend();
  const ks::Regions one = ks::single_region(target.triangle_count());
  auto weights_of_both = [&](ks::MirrorUse use) {
    ks::JobOptions options;
    options.mirror = use;
    const ks::JobResult r = ks::run_retarget(source, "s", target, "t", names, &one, nullptr, *backend, options);
    for (const auto& s : r.shapes)
      if (s.name == "smileBoth") return Eigen::MatrixXd(s.weights);
    throw std::runtime_error("no smileBoth");
  };
  const Eigen::MatrixXd own = weights_of_both(ks::MirrorUse::own_shape);
  const Eigen::MatrixXd blend = weights_of_both(ks::MirrorUse::blend);
  ASSERT_EQ(own.cols(), 2);  // smileLeft, then the mirrored smileRight
  EXPECT_EQ(own(0, 1), 0.0);
  // smileBoth's displacement is exactly left + right, the transferred examples
  // nearly so: both weights near one.
  EXPECT_NEAR(blend(0, 0), 1.0, 0.05);
  EXPECT_NEAR(blend(0, 1), 1.0, 0.05);
}

TEST(Mirror, AnAsymmetricTargetGetsNoMirroredExamples) {
  // The same scene on a target with a large swelling on one cheek: more than
  // 5% of its vertices reflect far from the surface, so the reflection of
  // smileLeft is not this character's right smile and none is made.
  ks::BlendshapeSet source;
  source.neutral = ks::testing::dome_grid(21);
  for (const auto& [name, sx] : {std::pair{"smileLeft", 1.0}, std::pair{"smileRight", -1.0}}) {
    source.names.push_back(name);
    source.shapes.push_back(source.neutral.V + bump(source.neutral.V, sx * 0.45, -0.4, 0.3, {sx * 0.08, 0.06, 0.0}));
  }
  ks::BlendshapeSet target;
  target.neutral = symmetric_face(21);
  for (Eigen::Index v = 0; v < target.neutral.V.rows(); ++v) {
    const double q = (std::pow(target.neutral.V(v, 0) - 0.8, 2) + std::pow(target.neutral.V(v, 1), 2)) / 0.25;
    if (q < 1) target.neutral.V(v, 2) += 0.3 * (1 - q) * (1 - q);
  }
  target.names = {"smileLeft"};
  target.shapes = {target.neutral.V + bump(target.neutral.V, 0.63, -0.32, 0.35, {0.13, 0.1, 0.06})};
  auto backend = ks::make_reference_backend();
  const ks::Regions one = ks::single_region(target.triangle_count());
  const ks::JobResult r =
      ks::run_retarget(source, "s", target, "t.glb", {{"smileLeft", {"smileLeft"}}}, &one, nullptr, *backend, {});
  EXPECT_GT(r.mirror_residual_p95, 0.01);
  EXPECT_TRUE(r.mirrored.empty());
  EXPECT_TRUE(std::any_of(r.notes.begin(), r.notes.end(), [](const std::string& n) {
    return n.rfind("t.glb: not symmetric enough for mirrored examples", 0) == 0;
  }));
  for (const auto& s : r.shapes) EXPECT_TRUE(s.mirrored_from.empty()) << s.name;
}
