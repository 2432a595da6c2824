// The fast CPU backend (what `--backend auto` runs without a GPU) agrees with
// the double reference across characters of different topology: MakeHuman's
// head (with separate eyes and teeth) onto ICT-FaceKit's face through the
// marker correspondence, every ARKit shape the pairs file maps, with the
// default options of `keysmith retarget` and the README's five examples.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "compute/kernels.h"
#include "host/io/blendshape_io.h"
#include "host/io/markers.h"
#include "host/io/pairs.h"
#include "host/method/correspondence/correspondence_cache.h"
#include "host/method/pipeline.h"
#include "tests/method/parity_support.h"
#include "tests/support/test_data.h"
#include "tests/support/test_support.h"

namespace ks = keysmith;

namespace {

const std::string kData = std::string(KEYSMITH_DATA_DIR);
constexpr double kParity = 1e-5;  // of the bounding-box diagonal, as on the full head

}  // namespace

TEST(CrossCharacterParity, FastCpuAgreesWithTheReferenceOnMakeHumanToIctFace) {
  const std::string source_path = kData + "/makehuman/makehuman_head.glb", target_path = kData + "/ict/ict_face.glb",
                    markers_path = kData + "/markers_makehuman_head_to_ict_face.txt",
                    pairs_path = kData + "/pairs_makehuman_head_to_ict.tsv";
  REQUIRE_TEST_DATA(std::filesystem::exists(source_path));
  const ks::BlendshapeSet source = ks::read_gltf(source_path), target = ks::read_gltf(target_path);
  const auto names = ks::match_names(source.names, target.names, ks::read_pairs(pairs_path), pairs_path);
  const auto markers = ks::read_markers(markers_path, source.vertex_count(), target.vertex_count());
  const ks::ResolvedCorrespondence c =
      ks::load_or_solve_correspondence("", source.neutral, target.neutral, markers, markers_path);
  ks::JobOptions options;
  options.examples = {"jawOpen", "eyeBlinkLeft", "mouthSmileLeft", "mouthPucker", "browInnerUp"};
  options.correction = ks::Correction::mapping;  // the chain's blend; the amplitude is the same host code on both
  const double diagonal = ks::bounding_box_diagonal(target.neutral.V);
  const auto reference = ks::make_reference_backend(), fast = ks::make_cpu_backend();
  const auto run = [&](bool retarget, ks::KernelBackend& backend) {
    return retarget
               ? ks::run_retarget(source, source_path, target, target_path, names, nullptr, &c.correspondence, backend,
                                  options)
               : ks::run_transfer(source, source_path, target, target_path, names, &c.correspondence, backend, options);
  };
  const ks::JobResult t_ref = run(false, *reference), t_fast = run(false, *fast);
  const ks::JobResult r_ref = run(true, *reference), r_fast = run(true, *fast);
  ASSERT_EQ(r_ref.failed_count(), 0);
  ASSERT_GT(r_ref.shapes.size(), 40u);
  const double transfer_gap = ks::testing::max_result_gap(t_ref, t_fast, diagonal, kParity, "transfer");
  const double retarget_gap = ks::testing::max_result_gap(r_ref, r_fast, diagonal, kParity, "retarget");
  keysmith::testing::record("measured", "max vertex gap, fraction of the diagonal: transfer ", transfer_gap,
                            ", retarget ", retarget_gap, " (", fast->name(), ", ", r_ref.shapes.size(), " shapes)");
}
