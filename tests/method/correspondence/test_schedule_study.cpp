// Which differences from an independent implementation of the correspondence
// matter (docs/correspondence.md, "Which differences matter"), measured on
// MakeHuman head -> ICT face: plain transfer and the default retarget through
// each variant's correspondence, scored on the 46 held-out expressions. The
// independent implementation's schedule (closeness weights 1, 10, 100, 1000,
// 5000 with more closest-point updates per step), a wider search radius and
// closest points accepted on the target's rims each move plain transfer by
// less than 2% (to 0.602-0.615%, not to its 0.591%), and every one makes the
// default retarget worse: the fit is not where the difference lies.
#include <gtest/gtest.h>

#include <iostream>

#include "compute/kernels.h"
#include "host/analysis/evaluate.h"
#include "host/io/blendshape_io.h"
#include "host/io/markers.h"
#include "host/io/pairs.h"
#include "host/method/correspondence/correspondence_solve.h"
#include "host/method/pipeline.h"
#include "tests/support/shared_pairs.h"
#include "tests/support/test_data.h"

namespace ks = keysmith;

TEST(CorrespondenceStudy, TheFitsScheduleIsNotWhatSeparatesTransferFromTheIndependentOne) {
  REQUIRE_TEST_DATA(ks::testing::has_shared_data());
  const ks::testing::MakeHumanToIctFace pair;
  const std::string &source_path = pair.source_path, &target_path = pair.target_path, &pairs_path = pair.pairs_path;
  const ks::BlendshapeSet &source = pair.source, &target = pair.target;
  const std::vector<ks::Marker>& markers = pair.markers;
  const std::vector<ks::NamePair>& pairs = pair.pairs;
  const auto names = ks::match_names(source.names, target.names, pairs, pairs_path);
  ks::EvaluateOptions held_out;
  held_out.exclude = {"jawOpen", "eyeBlink_L", "mouthSmile_L", "mouthPucker", "browInnerUp_L", "browInnerUp_R"};
  ks::JobOptions retarget_options;
  retarget_options.examples = {"jawOpen", "eyeBlinkLeft", "mouthSmileLeft", "mouthPucker", "browInnerUp"};
  // The study was made with the retarget default of its day, 18 automatic
  // regions with soft borders (docs/correspondence.md); kept so.
  retarget_options.automatic_regions = true;
  auto backend = ks::make_cpu_backend();

  struct Scores {
    double transfer = 0, retarget = 0;
  };
  auto score = [&](const ks::CorrespondenceOptions& options) {
    const ks::CorrespondenceSolve solved =
        ks::solve_correspondence(source.neutral, target.neutral, markers, "m", options);
    const ks::JobResult t =
        ks::run_transfer(source, source_path, target, target_path, names, &solved.correspondence, *backend, {});
    const ks::JobResult r = ks::run_retarget(source, source_path, target, target_path, names, nullptr,
                                             &solved.correspondence, *backend, retarget_options);
    return Scores{ks::evaluate(ks::result_set(target, t), "t", target, target_path, pairs, held_out).mean_of_means(),
                  ks::evaluate(ks::result_set(target, r), "r", target, target_path, pairs, held_out).mean_of_means()};
  };
  // Without keeping far triangles at rest, which the independent
  // implementation does not do: the fits alone are compared.
  ks::CorrespondenceOptions defaults;
  defaults.keep_rest_distance = 0;
  ks::CorrespondenceOptions schedule = defaults, wide = defaults, rims = defaults;
  schedule.closest_weights = {1, 10, 100, 1000, 5000};
  schedule.iterations_per_step = 2;
  wide.max_distance = 0.06;
  rims.reject_boundary = false;
  const Scores base = score(defaults);
  for (const auto& [label, options] :
       {std::pair{"independent schedule", &schedule}, std::pair{"radius 6% of the diagonal", &wide},
        std::pair{"closest points on rims accepted", &rims}}) {
    const Scores s = score(*options);
    std::cout << label << ": plain transfer " << s.transfer << "% (default " << base.transfer << "%), retarget "
              << s.retarget << "% (default " << base.retarget << "%)\n";
    EXPECT_NEAR(s.transfer / base.transfer, 1.0, 0.02) << label;
    EXPECT_GT(s.retarget, base.retarget) << label;
  }
}
