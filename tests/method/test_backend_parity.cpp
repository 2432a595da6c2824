// The GPU path and the CPU reference agree on the whole method, on a real
// character: the bundled ICT face, all 20 expressions, with 18 automatic
// regions so the blend uses many weights. Runs on lavapipe in CI (.ci/run);
// skips where no Vulkan device exists, unless KEYSMITH_REQUIRE_VULKAN=1.
#include <gtest/gtest.h>

#include <cstdlib>

#include "compute/kernels.h"
#include "compute/vulkan/vulkan_backend.h"
#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "host/method/auto_regions.h"
#include "host/method/pipeline.h"
#include "tests/support/test_support.h"

namespace ks = keysmith;

namespace {

// Float32 kernels against double: measured 1.0e-6 (transfer) and 1.1e-6
// (retarget, 18 regions, soft borders) of the diagonal on this pair on lavapipe;
// the bar (README, "The GPU path") is 1e-5 of the bounding-box diagonal.
constexpr double kParity = 1e-5;

std::unique_ptr<ks::KernelBackend> vulkan_or_skip(std::string& why) {
  try {
    return ks::make_vulkan_backend();
  } catch (const ks::DeviceError& e) {
    why = e.what();
    return nullptr;
  }
}

double max_distance(const ks::JobResult& a, const ks::JobResult& b) {
  double worst = 0;
  for (size_t k = 0; k < a.shapes.size(); ++k)
    worst = std::max(worst, (a.shapes[k].X - b.shapes[k].X).rowwise().norm().maxCoeff());
  return worst;
}

}  // namespace

TEST(BackendParity, RetargetAndTransferAgreeOnIctFace) {
  std::string why;
  auto gpu = vulkan_or_skip(why);
  if (!gpu) {
    const char* require = std::getenv("KEYSMITH_REQUIRE_VULKAN");
    if (require && std::string(require) == "1") FAIL() << "KEYSMITH_REQUIRE_VULKAN=1 but no Vulkan device: " << why;
    GTEST_SKIP() << "no Vulkan device: " << why;
  }
  auto cpu = ks::make_reference_backend();
  const std::string dir = std::string(KEYSMITH_SOURCE_DIR) + "/examples/ict_face";
  const ks::BlendshapeSet source = ks::read_gltf(dir + "/source.glb");
  const ks::BlendshapeSet target = ks::read_gltf(dir + "/target.glb");
  const auto names = ks::match_names(source.names, target.names, std::nullopt);
  ks::AutoRegionOptions ro;
  ro.count = 18;
  const ks::Regions regions =
      ks::automatic_regions(target.neutral.V, target.neutral.F, ks::example_displacements(target, {}), ro);
  const double diag = ks::bounding_box_diagonal(target.neutral.V);
  ks::JobOptions options;
  options.batch_size = 7;  // several batches, one partial

  const auto t_cpu = ks::run_transfer(source, "source", target, "target", names, nullptr, *cpu, options);
  const auto t_gpu = ks::run_transfer(source, "source", target, "target", names, nullptr, *gpu, options);
  const double transfer_gap = max_distance(t_cpu, t_gpu) / diag;
  EXPECT_LT(transfer_gap, kParity);

  options.correction = ks::Correction::mapping;  // the chain's blend, on both backends
  const auto r_cpu = ks::run_retarget(source, "source", target, "target", names, &regions, nullptr, *cpu, options);
  const auto r_gpu = ks::run_retarget(source, "source", target, "target", names, &regions, nullptr, *gpu, options);
  ASSERT_EQ(r_gpu.failed_count(), 0);
  // The weights themselves agree: the ridge of region_weights keeps regions
  // the examples barely move from amplifying float rounding (measured 3.7e-4;
  // without the ridge 0.26).
  double weight_gap = 0;
  for (size_t k = 0; k < r_cpu.shapes.size(); ++k)
    weight_gap = std::max(weight_gap, (r_cpu.shapes[k].weights - r_gpu.shapes[k].weights).cwiseAbs().maxCoeff());
  EXPECT_LT(weight_gap, 1e-2);
  const double retarget_gap = max_distance(r_cpu, r_gpu) / diag;
  EXPECT_LT(retarget_gap, kParity);
  keysmith::testing::record("measured", "max vertex gap, fraction of the diagonal: transfer ", transfer_gap,
                            ", retarget ", retarget_gap, " (", gpu->name(), ")");
  RecordProperty("transfer_gap", std::to_string(transfer_gap));
  RecordProperty("retarget_gap", std::to_string(retarget_gap));
}
