// Deformation transfer as a stage (docs/method.md §1) and the training set
// (§2): the solver object on its own, the one-call form, example selection
// with mirrored examples, and the mappings of examples that equal their
// transfer.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "compute/kernels.h"
#include "host/core/errors.h"
#include "host/method/pipeline.h"
#include "host/method/target_model.h"
#include "host/method/training_set.h"
#include "host/method/transfer.h"
#include "tests/support/synthetic_face.h"
#include "tests/support/test_support.h"

namespace ks = keysmith;

namespace {

ks::BlendshapeSet expressions(const ks::Mesh& neutral) {
  ks::BlendshapeSet s;
  s.neutral = neutral;
  const Eigen::MatrixXd& V = neutral.V;
  s.names = {"jawOpen", "smile_L", "smile_R"};
  s.shapes = {V + ks::testing::bump(V, 0.0, -0.5, 0.4, {0, -0.15, 0.05}),
              V + ks::testing::bump(V, 0.5, -0.3, 0.3, {0.06, 0.05, 0}),
              V + ks::testing::bump(V, -0.5, -0.3, 0.3, {-0.06, 0.05, 0})};
  return s;
}

// Gradients reproduce a shape of the same mesh exactly; double rounding of the
// solve is about 1e-13 of the mesh size.
constexpr double kExact = 1e-10;

}  // namespace

TEST(Transfer, OntoItselfEveryExpressionComesBackExactly) {
  const ks::BlendshapeSet s = expressions(ks::testing::dome_grid(11));
  auto cpu = ks::make_reference_backend();
  const auto out = ks::transfer_shapes(s, s, *cpu);
  ASSERT_EQ(out.size(), s.shapes.size());
  for (size_t k = 0; k < out.size(); ++k) EXPECT_LT((out[k] - s.shapes[k]).cwiseAbs().maxCoeff(), kExact) << k;
}

TEST(Transfer, TheIdentityCorrespondenceReusesTheTargetsSystem) {
  const ks::BlendshapeSet s = expressions(ks::testing::dome_grid(7));
  ks::BlendshapeSet t;
  t.neutral = ks::testing::proportioned_target(s.neutral);
  const ks::TargetModel tm = ks::prepare_target(t);
  ks::StageClock clock;
  auto cpu = ks::make_reference_backend();
  ks::DeformationTransfer transfer(s.neutral, "s.glb", tm, "t.glb", nullptr, *cpu, clock);
  EXPECT_EQ(&transfer.system(), tm.identity_system.get());
  EXPECT_EQ(transfer.rows().rows(), tm.identity_rows.rows());
  // A transferred neutral is the target's neutral: zero displacement.
  EXPECT_LT(transfer.transfer({s.neutral.V}).D[0].cwiseAbs().maxCoeff(), kExact);
}

// A target of the same topology placed elsewhere (a hundredth of the size, a
// quarter turn about y, moved: another tool's units and axes) gets the
// source's motion in its own frame: its result is the placed copy of the
// result on the unplaced target. The quarter turn keeps the anchor's
// per-axis medians exact; `puff` moves every vertex, so its translation
// comes from the anchor alone and shows a motion carried at the wrong scale.
TEST(Transfer, ASameTopologyTargetInAnotherFrameGetsTheMotionInItsFrame) {
  ks::BlendshapeSet s = expressions(ks::testing::dome_grid(9));
  s.names.push_back("puff");
  s.shapes.push_back(s.neutral.V + ks::testing::bump(s.neutral.V, 0.0, 0.0, 4.0, {0.02, 0.03, 0.1}));
  ks::BlendshapeSet t, placed;
  t.neutral = ks::testing::proportioned_target(s.neutral);
  const double scale = 0.01;
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::RowVector3d move(0.0, 1.6, 0.3);
  auto place = [&](const Eigen::MatrixXd& X) -> Eigen::MatrixXd {
    return ((scale * X * turn.transpose()).rowwise() + move).eval();
  };
  placed.neutral = t.neutral;
  placed.neutral.V = place(t.neutral.V);
  auto cpu = ks::make_reference_backend();
  const auto plain = ks::transfer_shapes(s, t, *cpu), moved = ks::transfer_shapes(s, placed, *cpu);
  const double diagonal = ks::bounding_box_diagonal(placed.neutral.V);
  for (size_t k = 0; k < plain.size(); ++k)
    EXPECT_LT((moved[k] - place(plain[k])).rowwise().norm().maxCoeff() / diagonal, kExact) << s.names[k];
}

TEST(Transfer, DifferentTopologyWithoutACorrespondenceIsRefused) {
  const ks::BlendshapeSet s = expressions(ks::testing::dome_grid(7));
  ks::BlendshapeSet t;
  t.neutral = ks::testing::dome_grid(8);
  const ks::TargetModel tm = ks::prepare_target(t);
  ks::StageClock clock;
  auto cpu = ks::make_reference_backend();
  const std::string error =
      ks::testing::error_of([&] { ks::DeformationTransfer(s.neutral, "s.glb", tm, "t.glb", nullptr, *cpu, clock); });
  EXPECT_NE(error.find("s.glb: topology differs from t.glb"), std::string::npos) << error;
}

// A spike is caught: a correspondence that gives every target triangle the
// gradient of one small source triangle turned a quarter turn (as a mouth
// interior may copy a far, unlike source triangle) turns the whole target,
// whose far side then moves many times farther than anything in the source
// expression; the job warns and names the shape. The plain expressions of
// the same set stay near 1.
TEST(Transfer, AVertexSentFarBeyondTheSourcesMotionIsWarnedOf) {
  ks::BlendshapeSet s = expressions(ks::testing::dome_grid(9));
  // "turn": triangle 0's corners turned a quarter about its centroid, in its plane.
  Eigen::MatrixXd turned = s.neutral.V;
  const Eigen::RowVector3d centre =
      (s.neutral.V.row(s.neutral.F(0, 0)) + s.neutral.V.row(s.neutral.F(0, 1)) + s.neutral.V.row(s.neutral.F(0, 2))) /
      3.0;
  for (int c = 0; c < 3; ++c) {
    const Eigen::RowVector3d r = s.neutral.V.row(s.neutral.F(0, c)) - centre;
    turned.row(s.neutral.F(0, c)) = centre + Eigen::RowVector3d(-r(1), r(0), r(2));
  }
  s.names.push_back("turn");
  s.shapes.push_back(turned);
  ks::BlendshapeSet t;
  t.neutral = ks::testing::dome_grid(9);
  ks::Correspondence c =
      ks::identity_correspondence(s.neutral, t.neutral, "s.glb", "t.glb");  // the identity's vertex points
  c.target_triangle = Eigen::VectorXi::LinSpaced(t.neutral.F.rows(), 0, static_cast<int>(t.neutral.F.rows()) - 1);
  c.source_triangle = Eigen::VectorXi::Zero(c.target_triangle.size());
  auto cpu = ks::make_reference_backend();
  const auto names = ks::match_names(s.names, s.names, std::nullopt);
  const ks::JobResult spiked = ks::run_transfer(s, "s.glb", t, "t.glb", names, &c, *cpu, {});
  const ks::JobResult plain = ks::run_transfer(s, "s.glb", t, "t.glb", names, nullptr, *cpu, {});
  ASSERT_EQ(spiked.shapes.size(), 4u);
  const ks::ShapeResult& turn = spiked.shapes[3];
  EXPECT_EQ(turn.name, "turn");
  EXPECT_GT(turn.overshoot, ks::kOvershootLimit);
  ASSERT_EQ(spiked.warnings.size(), 1u);
  EXPECT_NE(spiked.warnings[0].find("turn "), std::string::npos) << spiked.warnings[0];
  for (const ks::ShapeResult& shape : plain.shapes) EXPECT_LT(shape.overshoot, 1.5) << shape.name;
  EXPECT_TRUE(plain.warnings.empty());
}

TEST(TrainingSet, ExamplesFollowTheTargetFileOrderAndMirroredOnesComeLast) {
  const ks::BlendshapeSet s = expressions(ks::testing::dome_grid(9));
  ks::BlendshapeSet t = s;  // the target's own shapes, in another order
  t.names = {"smile_L", "jawOpen"};
  t.shapes = {s.shapes[1], s.shapes[0]};
  const ks::TargetModel tm = ks::prepare_target(t);
  const auto names = ks::match_names(s.names, t.names, std::nullopt);
  ks::StageClock clock;
  const auto source = ks::memory_shape_source(s, "s.glb");
  const ks::TrainingSet own =
      ks::select_training_set(*source, t, "t.glb", names, tm, {}, ks::MirrorUse::own_shape, clock);
  ASSERT_EQ(own.size(), 3);
  EXPECT_EQ(own.names(), (std::vector<std::string>{"smile_L", "jawOpen", "smile_R"}));
  EXPECT_EQ(own.examples[2].mirrored_from, "smile_L");
  EXPECT_EQ(own.example_of(2), 2);                   // source smile_R
  EXPECT_EQ(own.blended, (std::vector<int>{0, 1}));  // own shape only: not blended
  ASSERT_EQ(own.mirrored.size(), 1u);
  // The grid is symmetric in x: the mirrored smile_L is smile_R.
  EXPECT_LT((own.examples[2].t_file - s.shapes[2]).cwiseAbs().maxCoeff(), 1e-9);
  const ks::TrainingSet blend =
      ks::select_training_set(*source, t, "t.glb", names, tm, {}, ks::MirrorUse::blend, clock);
  EXPECT_EQ(blend.blended, (std::vector<int>{0, 1, 2}));
  const ks::TrainingSet off =
      ks::select_training_set(*source, t, "t.glb", names, tm, {"jawOpen"}, ks::MirrorUse::off, clock);
  EXPECT_EQ(off.names(), (std::vector<std::string>{"jawOpen"}));
  EXPECT_EQ(ks::testing::error_of([&] {
              ks::select_training_set(*source, t, "t.glb", names, tm, {"browUp"}, ks::MirrorUse::off, clock);
            }),
            "t.glb: --examples names 'browUp', which is no target shape paired with a source expression");
}

TEST(TrainingSet, AnExampleEqualToItsTransferHasTheIdentityMapping) {
  const ks::BlendshapeSet s = expressions(ks::testing::dome_grid(9));
  const ks::BlendshapeSet& t = s;  // same mesh: the transfer of each expression is the artist's shape
  const ks::TargetModel tm = ks::prepare_target(t);
  const auto names = ks::match_names(s.names, t.names, std::nullopt);
  ks::StageClock clock;
  auto cpu = ks::make_reference_backend();
  const auto source = ks::memory_shape_source(s, "s.glb");
  ks::DeformationTransfer transfer(s.neutral, "s.glb", tm, "t.glb", nullptr, *cpu, clock);
  const ks::TrainingSet set = ks::select_training_set(*source, t, "t.glb", names, tm, {}, ks::MirrorUse::off, clock);
  const ks::TrainedMappings trained = ks::train_mappings(set, *source, transfer, tm, *cpu, clock);
  ASSERT_EQ(trained.maps.examples(), 3);
  for (int m = 0; m < 3; ++m) {
    EXPECT_LT((trained.E[m]).cwiseAbs().maxCoeff(), kExact);
    EXPECT_LT((trained.maps.quat[m].col(0).array() - 1.0).abs().maxCoeff(), 1e-9);
    EXPECT_LT(trained.maps.quat[m].rightCols(3).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT(trained.maps.log_sym[m].cwiseAbs().maxCoeff(), 1e-9);
  }
  EXPECT_TRUE(trained.notes.empty());
}
