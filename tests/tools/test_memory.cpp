// A job's memory depends on the meshes and the batch, not on the number of
// expressions: `keysmith retarget` over 300 and over 3,000 generated shapes of
// a small mesh, each in a child process whose peak resident size the kernel
// reports (wait4's rusage), and the output bytes do not depend on the batch
// size or the thread count.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "host/io/blendshape_io.h"
#include "host/io/glb_writer.h"
#include "tests/support/cli_runner.h"
#include "tests/support/synthetic_face.h"
#include "tests/support/test_support.h"

namespace ks = keysmith;

namespace {

// 2,500 vertices: each shape is 30 KB in the file and 60 KB in memory.
constexpr int kGrid = 50;

// A source of `count` random mixes of six bump expressions, written one at a
// time (GlbWriter streams), and a target of other proportions whose three
// examples are the first three expressions, restyled.
void write_scene(const std::string& source_path, const std::string& target_path, int count) {
  const ks::Mesh neutral = ks::testing::dome_grid(kGrid);
  std::vector<Eigen::MatrixXd> bumps;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.7, 0.7), w(0.0, 1.0);
  for (int b = 0; b < 6; ++b)
    bumps.push_back(ks::testing::bump(neutral.V, u(rng), u(rng), 0.35, {0.05 * u(rng), 0.05 * u(rng), 0.08}));
  ks::GlbWriter source(source_path, neutral);
  const char* named[] = {"exprA", "exprB", "exprC"};
  for (int k = 0; k < count; ++k) {
    Eigen::MatrixXd X = neutral.V;
    if (k < 3) {
      X += bumps[static_cast<size_t>(k)];
      source.add(named[k], X);
      continue;
    }
    for (const Eigen::MatrixXd& B : bumps) X += w(rng) * B;
    source.add("frame_" + std::to_string(k), X);
  }
  source.finish();
  const ks::Mesh target = ks::testing::proportioned_target(neutral);
  ks::GlbWriter examples(target_path, target);
  for (int k = 0; k < 3; ++k) examples.add(named[k], target.V + 1.3 * bumps[static_cast<size_t>(k)]);
  examples.finish();
}

// Runs `keysmith args` in a child; its exit code and peak resident size.
struct ChildRun {
  int code = -1;
  long peak_kib = 0;
};

ChildRun run_child(const std::string& args) {
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string command = std::string(KEYSMITH_BINARY) + " " + args + " > /dev/null 2>&1";
    execl("/bin/sh", "sh", "-c", ("exec " + command).c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  ChildRun run;
  int status = 0;
  rusage usage{};
  if (wait4(pid, &status, 0, &usage) == pid && WIFEXITED(status)) run.code = WEXITSTATUS(status);
  run.peak_kib = usage.ru_maxrss;  // KiB on Linux
  return run;
}

}  // namespace

TEST(Memory, PeakDoesNotGrowWithTheNumberOfShapes) {
  ks::testing::TempDir dir;
  const int few = 300, many = 3000;
  write_scene(dir.file("few.glb"), dir.file("target.glb"), few);
  write_scene(dir.file("many.glb"), dir.file("target.glb"), many);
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
  write_scene(dir.file("source.glb"), dir.file("target.glb"), 40);
  const std::string job = "retarget --source " + dir.file("source.glb") + " --target " + dir.file("target.glb") +
                          " --backend cpu --out ";
  ASSERT_EQ(run_child(job + dir.file("a.glb")).code, 0);
  ASSERT_EQ(run_child(job + dir.file("b.glb") + " --batch 7 --threads 1").code, 0);
  ASSERT_EQ(run_child(job + dir.file("c.glb") + " --batch 64 --threads 3").code, 0);
  const std::string a = ks::testing::slurp(dir.file("a.glb"));
  EXPECT_FALSE(a.empty());
  EXPECT_EQ(a, ks::testing::slurp(dir.file("b.glb")));
  EXPECT_EQ(a, ks::testing::slurp(dir.file("c.glb")));
}
