// A job's memory depends on the meshes and the batch, not on the number of
// expressions: `keysmith retarget` over 300 and over 3,000 generated shapes of
// a small mesh, each in a child process whose peak resident size the kernel
// reports (wait4's rusage), and the output bytes do not depend on the batch
// size or the thread count.
#include <gtest/gtest.h>

#include <string>

#include "tests/support/batch_scene.h"
#include "tests/support/test_support.h"

namespace ks = keysmith;

namespace {

using ks::testing::run_child;
using ks::testing::write_batch_scene;
using ChildRun = ks::testing::ChildRun;

}  // namespace

TEST(Memory, PeakDoesNotGrowWithTheNumberOfShapes) {
  ks::testing::TempDir dir;
  const int few = 300, many = 3000;
  write_batch_scene(dir.file("few.glb"), dir.file("target.glb"), few);
  write_batch_scene(dir.file("many.glb"), dir.file("target.glb"), many);
  auto job = [&](const std::string& source) {
    return run_child("retarget --source " + source + " --target " + dir.file("target.glb") + " --out " +
                     dir.file("out.glb") + " --report " + dir.file("report.json") + " --backend cpu");
  };
  const ChildRun a = job(dir.file("few.glb")), b = job(dir.file("many.glb"));
  ASSERT_EQ(a.code, 0);
  ASSERT_EQ(b.code, 0);
  // Holding the 2,700 extra shapes (sources, results, report entries) would
  // take 2,700 x 2,500 x 3 doubles x 2 = 324 MB; a job that streams them grows
  // by the few hundred bytes of JSON each output shape keeps (about 1 MB).
  // 16 MB leaves room for allocator noise and is still 20x below holding them.
  const long growth_kib = b.peak_kib - a.peak_kib;
  RecordProperty("peak_kib_300_shapes", std::to_string(a.peak_kib));
  RecordProperty("peak_kib_3000_shapes", std::to_string(b.peak_kib));
  EXPECT_LT(growth_kib, 16 * 1024) << a.peak_kib << " KiB for " << few << " shapes, " << b.peak_kib << " KiB for "
                                   << many;
}

TEST(Memory, OutputBytesDependOnNeitherBatchNorThreads) {
  ks::testing::TempDir dir;
  write_batch_scene(dir.file("source.glb"), dir.file("target.glb"), 40);
  const std::string job =
      "retarget --source " + dir.file("source.glb") + " --target " + dir.file("target.glb") + " --backend cpu --out ";
  ASSERT_EQ(run_child(job + dir.file("a.glb")).code, 0);
  ASSERT_EQ(run_child(job + dir.file("b.glb") + " --batch 7 --threads 1").code, 0);
  ASSERT_EQ(run_child(job + dir.file("c.glb") + " --batch 64 --threads 3").code, 0);
  const std::string a = ks::testing::slurp(dir.file("a.glb"));
  EXPECT_FALSE(a.empty());
  EXPECT_EQ(a, ks::testing::slurp(dir.file("b.glb")));
  EXPECT_EQ(a, ks::testing::slurp(dir.file("c.glb")));
}
