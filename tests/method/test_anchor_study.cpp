// Why each piece's translation is the median of (carried - D)
// (anchor_displacement, poisson_system.h), measured on a real pair: plain
// transfer MakeHuman head -> ICT face through its markers, the 46 held-out
// expressions scored against ICT's own shapes. A translation chosen to fit the
// moving part instead (the mean of carried - D over the vertices the carried
// source displacement moves) lowers the usual score, the mean error over
// moving vertices, by about a sixth; it does so by sliding the still part
// of the face (the forehead of a jawOpen) by just under the moving threshold,
// where that score does not look. `evaluate`'s drift column sees it.
#include <gtest/gtest.h>

#include <iostream>

#include "compute/kernels.h"
#include "host/analysis/evaluate.h"
#include "host/io/blendshape_io.h"
#include "host/io/pairs.h"
#include "host/method/target_model.h"
#include "host/method/transfer.h"
#include "tests/support/shared_pairs.h"
#include "tests/support/test_data.h"

namespace ks = keysmith;

namespace {

// Each piece of D moved by the mean of (reference - D) over its vertices
// whose reference displacement exceeds `threshold` (all of them for a
// negative one).
void anchor_to_mean(Eigen::MatrixXd& D, const Eigen::MatrixXd& reference, const ks::PoissonSystem& system,
                    double threshold) {
  const std::vector<int>& start = system.piece_start();
  const std::vector<int>& vertex = system.piece_vertex();
  for (size_t q = 0; q + 1 < start.size(); ++q) {
    Eigen::RowVector3d sum = Eigen::RowVector3d::Zero();
    int count = 0;
    for (int e = start[q]; e < start[q + 1]; ++e)
      if (reference.row(vertex[e]).norm() > threshold) sum += reference.row(vertex[e]) - D.row(vertex[e]), ++count;
    if (count == 0) continue;
    for (int e = start[q]; e < start[q + 1]; ++e) D.row(vertex[e]) += sum / count;
  }
}

}  // namespace

TEST(AnchorStudy, TheMedianKeepsTheStillPartStillWhereAMovingMeanWouldGameTheScore) {
  REQUIRE_TEST_DATA(ks::testing::has_shared_data());
  const ks::testing::MakeHumanToIctFace pair;
  const std::string &source_path = pair.source_path, &target_path = pair.target_path;
  const ks::BlendshapeSet &source = pair.source, &target = pair.target;
  const ks::CorrespondenceSolve solved = pair.default_correspondence();
  const std::vector<ks::NamePair>& pairs = pair.pairs;

  ks::BlendshapeSet shapes;  // the source expressions the target has, by source name
  for (const ks::NamePair& p : pair.matched_names())
    if (p.in_target) shapes.names.push_back(p.source), shapes.shapes.push_back(source.shapes[source.find(p.source)]);

  const ks::TargetModel tm = ks::prepare_target(target);
  ks::StageClock clock;
  auto backend = ks::make_reference_backend();
  ks::DeformationTransfer transfer(source.neutral, source_path, tm, target_path, &solved.correspondence, *backend,
                                   clock);
  const ks::DeformationTransfer::Batch batch = transfer.transfer(shapes.shapes, -1);

  ks::EvaluateOptions options;
  options.exclude = {"jawOpen", "eyeBlink_L", "mouthSmile_L", "mouthPucker", "browInnerUp_L", "browInnerUp_R"};
  const double threshold = options.moving_threshold * ks::bounding_box_diagonal(tm.V0);
  // Scores the transfer with each piece's translation chosen by `anchor`.
  auto score = [&](const std::function<void(Eigen::MatrixXd&, const Eigen::MatrixXd&)>& anchor) {
    ks::BlendshapeSet result = shapes;
    result.neutral = target.neutral;
    for (size_t k = 0; k < shapes.shapes.size(); ++k) {
      Eigen::MatrixXd D = batch.D[k];
      anchor(D, batch.carried[k]);
      result.shapes[k] = tm.weld.to_file_positions(tm.V0 + D);
    }
    return ks::evaluate(result, "result", target, target_path, pairs, options);
  };
  const ks::Evaluation median = score([](Eigen::MatrixXd&, const Eigen::MatrixXd&) {});  // as transfer anchors
  const ks::Evaluation mean =
      score([&](Eigen::MatrixXd& D, const Eigen::MatrixXd& ref) { anchor_to_mean(D, ref, transfer.system(), -1.0); });
  const ks::Evaluation moving = score(
      [&](Eigen::MatrixXd& D, const Eigen::MatrixXd& ref) { anchor_to_mean(D, ref, transfer.system(), threshold); });
  ASSERT_EQ(median.scored_count(), 46);
  for (const auto& [label, e] : {std::pair{"median (keysmith)", &median}, std::pair{"mean", &mean},
                                 std::pair{"mean over the moving part", &moving}})
    std::cout << "anchor " << label << ": held-out mean over moving vertices " << e->mean_of_means()
              << "%, drift of still vertices " << e->mean_drift() << "%\n";
  // The moving part's mean scores better where the score looks...
  EXPECT_LT(moving.mean_of_means(), 0.9 * median.mean_of_means());
  // ...because the still part slides: more than twice the median's drift.
  EXPECT_GT(moving.mean_drift(), 2.0 * median.mean_drift());
  // The mean over all vertices lies between: a little of both.
  EXPECT_LT(mean.mean_of_means(), median.mean_of_means());
  EXPECT_GT(mean.mean_drift(), median.mean_drift());
}
