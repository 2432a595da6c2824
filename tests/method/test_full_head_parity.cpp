// The float backends (Vulkan, the fast CPU one) and the double reference
// agree on the whole method at full scale:
// ICT-FaceKit's full head (26,719 vertices, 52,220 triangles, with separate
// eyes, teeth, lashes), identity 000 onto the generic head, with the options
// of `keysmith retarget --regions auto` (18 automatic regions, soft
// borders 0.3, bounded weights, mirror own: the weights vary from triangle to
// triangle, unlike the default one region's) and the README's five examples. Runs on
// lavapipe in CI; skips where no Vulkan device exists unless
// KEYSMITH_REQUIRE_VULKAN=1.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "compute/kernels.h"
#include "compute/vulkan/vulkan_backend.h"
#include "host/core/errors.h"
#include "host/core/mesh.h"
#include "host/io/blendshape_io.h"
#include "host/method/pipeline.h"
#include "tests/method/parity_support.h"
#include "tests/support/test_data.h"
#include "tests/support/test_support.h"

namespace ks = keysmith;

namespace {

// The bar of README "The GPU path": 1e-5 of the bounding-box diagonal. Why
// float kernels can meet it: in displacement form (compute/chains.h) float
// rounds each triangle's gradient *change*, eps = 6e-8 relative to it, so the
// right-hand side errs by about eps times the corrections it carries, and
// the Poisson solve (in double) turns that into a vertex error of the same
// relative order times its amplification, far below 1e-5 of the diagonal;
// the old float path rounded the full gradients (relative to the identity)
// and reached 8.3e-5 here. Measured with the native chains on lavapipe, these
// 12 shapes: transfer 1.27e-6, retarget 9.9e-7 of the diagonal (both on
// mouthClose, which is also the largest of all 57 shapes through `keysmith
// transfer` and `keysmith retarget`); the fast CPU backend is of the same
// order (printed by the test).
constexpr double kParity = 1e-5;

const std::string kData = std::string(KEYSMITH_DATA_DIR);
const std::vector<std::string> kExamples = {"jawOpen", "eyeBlink_L", "mouthSmile_L", "mouthPucker", "browInnerUp_L"};
// Held-out shapes over the whole head: the jaw and mouth (large motion), the
// brows and nose, the eyes (eyeLookUp_L rotates an eyeball, a separate piece).
const std::vector<std::string> kShapes = {"jawLeft",        "jawForward",     "mouthClose",   "mouthFunnel",
                                          "mouthRollLower", "mouthStretch_R", "mouthFrown_R", "browDown_L",
                                          "cheekPuff_R",    "eyeSquint_R",    "eyeLookUp_L",  "noseSneer_L"};

ks::JobOptions automatic_regions() {
  ks::JobOptions options;
  options.correction = ks::Correction::mapping;
  options.automatic_regions = true;
  return options;
}

// The double reference's results on the full head, computed once for both
// tests (about 10 s on two cores).
struct Reference {
  ks::BlendshapeSet source, target;
  std::vector<ks::NamePair> names;
  ks::JobOptions options = automatic_regions();  // `keysmith retarget --correction mapping --regions auto`
  double diagonal = 0;
  ks::JobResult transfer, retarget;
};

const Reference& reference() {
  static const Reference r = [] {
    Reference r;
    const auto cpu = ks::make_reference_backend();
    r.source = ks::read_gltf(kData + "/ict/ict_identity000.glb");
    r.target = ks::read_gltf(kData + "/ict/ict.glb");
    r.names = ks::match_names(r.source.names, r.target.names, std::nullopt);
    r.diagonal = ks::bounding_box_diagonal(r.target.neutral.V);
    r.options.examples = kExamples;
    r.options.only = kShapes;
    r.transfer = ks::run_transfer(r.source, "source", r.target, "target", r.names, nullptr, *cpu, r.options);
    r.retarget = ks::run_retarget(r.source, "source", r.target, "target", r.names, nullptr, nullptr, *cpu, r.options);
    return r;
  }();
  return r;
}

// Runs both jobs on `backend` and checks them against the reference.
void expect_parity(ks::KernelBackend& backend) {
  const Reference& ref = reference();
  ASSERT_EQ(ref.retarget.failed_count(), 0);
  const auto t = ks::run_transfer(ref.source, "source", ref.target, "target", ref.names, nullptr, backend, ref.options);
  const double transfer_gap = ks::testing::max_result_gap(ref.transfer, t, ref.diagonal, kParity, "transfer");
  const auto r =
      ks::run_retarget(ref.source, "source", ref.target, "target", ref.names, nullptr, nullptr, backend, ref.options);
  ASSERT_EQ(r.failed_count(), 0);
  ASSERT_EQ(r.shapes.size(), kShapes.size());
  const double retarget_gap = ks::testing::max_result_gap(ref.retarget, r, ref.diagonal, kParity, "retarget");
  keysmith::testing::record("measured", "max vertex gap, fraction of the diagonal: transfer ", transfer_gap,
                            ", retarget ", retarget_gap, " (", backend.name(), ")");
  char gaps[64];
  std::snprintf(gaps, sizeof gaps, "%.3g", transfer_gap);
  ::testing::Test::RecordProperty("transfer_gap", gaps);
  std::snprintf(gaps, sizeof gaps, "%.3g", retarget_gap);
  ::testing::Test::RecordProperty("retarget_gap", gaps);
}

}  // namespace

TEST(FullHeadParity, VulkanAgreesWithTheReferenceOnIctFullHead) {
  REQUIRE_TEST_DATA(std::filesystem::exists(kData + "/ict/ict.glb"));
  std::unique_ptr<ks::KernelBackend> gpu;
  try {
    gpu = ks::make_vulkan_backend();
  } catch (const ks::DeviceError& e) {
    const char* require = std::getenv("KEYSMITH_REQUIRE_VULKAN");
    if (require && std::string(require) == "1")
      FAIL() << "KEYSMITH_REQUIRE_VULKAN=1 but no Vulkan device: " << e.what();
    GTEST_SKIP() << "no Vulkan device: " << e.what();
  }
  expect_parity(*gpu);
}

// The backend `auto` takes without a GPU, and so what most users run.
TEST(FullHeadParity, FastCpuAgreesWithTheReferenceOnIctFullHead) {
  REQUIRE_TEST_DATA(std::filesystem::exists(kData + "/ict/ict.glb"));
  expect_parity(*ks::make_cpu_backend());
}
