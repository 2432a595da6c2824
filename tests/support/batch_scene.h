// A large job on a small mesh, for the tests of streaming and batch jobs: a
// source of `count` generated expressions of a 2,500-vertex dome (30 KB each
// in the file) and a target of other proportions with three examples; and
// `keysmith` run in a child process whose exit, peak memory and signal the
// test sees.
#pragma once

#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstring>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "host/io/glb_writer.h"
#include "tests/support/cli_runner.h"
#include "tests/support/synthetic_face.h"

namespace keysmith::testing {

constexpr int kBatchSceneGrid = 50;  // 2,500 vertices

// Random mixes of six bump expressions, written one at a time (GlbWriter
// streams); the first three are named exprA..C and are the target's examples,
// restyled. Shapes listed in `broken` get vertex 0 moved by a sentinel
// 12345.5 in x, which break_sentinels() then turns into NaN in the file:
// those shapes cannot be read, and fail alone.
inline void write_batch_scene(const std::string& source_path, const std::string& target_path, int count,
                              const std::vector<int>& broken = {}) {
  const Mesh neutral = dome_grid(kBatchSceneGrid);
  std::vector<Eigen::MatrixXd> bumps;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.7, 0.7), w(0.0, 1.0);
  for (int b = 0; b < 6; ++b)
    bumps.push_back(bump(neutral.V, u(rng), u(rng), 0.35, {0.05 * u(rng), 0.05 * u(rng), 0.08}));
  GlbWriter source(source_path, neutral);
  const char* named[] = {"exprA", "exprB", "exprC"};
  for (int k = 0; k < count; ++k) {
    Eigen::MatrixXd X = neutral.V;
    if (k < 3) {
      X += bumps[static_cast<size_t>(k)];
      source.add(named[k], X);
      continue;
    }
    for (const Eigen::MatrixXd& B : bumps) X += w(rng) * B;
    for (int b : broken)
      if (b == k) X(0, 0) = neutral.V(0, 0) + 12345.5;
    source.add("frame_" + std::to_string(k), X);
  }
  source.finish();
  const Mesh target = proportioned_target(neutral);
  GlbWriter examples(target_path, target);
  for (int k = 0; k < 3; ++k) examples.add(named[k], target.V + 1.3 * bumps[static_cast<size_t>(k)]);
  examples.finish();
}

// Replaces every float32 12345.5 in the file by a NaN; returns how many.
inline int break_sentinels(const std::string& path) {
  std::string bytes = slurp(path);
  const float sentinel = 12345.5f, nan = std::numeric_limits<float>::quiet_NaN();
  std::string a(4, '\0'), b(4, '\0');
  std::memcpy(a.data(), &sentinel, 4);
  std::memcpy(b.data(), &nan, 4);
  int n = 0;
  for (size_t at = bytes.find(a); at != std::string::npos; at = bytes.find(a, at + 4), ++n) bytes.replace(at, 4, b);
  std::ofstream(path, std::ios::binary) << bytes;
  return n;
}

// `keysmith args` in a child: its exit code (or -signal) and peak resident size.
struct ChildRun {
  int code = -1;
  long peak_kib = 0;
};

inline pid_t start_keysmith(const std::string& args, const std::string& output = "/dev/null") {
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string command = std::string(KEYSMITH_BINARY) + " " + args + " > " + output + " 2>&1";
    execl("/bin/sh", "sh", "-c", ("exec " + command).c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  return pid;
}

inline ChildRun wait_keysmith(pid_t pid) {
  ChildRun run;
  int status = 0;
  rusage usage{};
  if (wait4(pid, &status, 0, &usage) == pid) {
    if (WIFEXITED(status)) run.code = WEXITSTATUS(status);
    if (WIFSIGNALED(status)) run.code = -WTERMSIG(status);
  }
  run.peak_kib = usage.ru_maxrss;  // KiB on Linux
  return run;
}

inline ChildRun run_child(const std::string& args, const std::string& output = "/dev/null") {
  return wait_keysmith(start_keysmith(args, output));
}

}  // namespace keysmith::testing
