// bench: times each stage of transfer and retarget on a real, large target per
// backend, and the floor that the rest should approach: the two Poisson
// back-substitutions every retargeted shape needs (transfer, then retarget),
// timed alone in the same run. One configuration per process, so the peak
// memory printed is that configuration's (scripts/bench.sh runs the matrix).
//
//   bench --data ../shared/data --backend cpu|vulkan [--shapes arkit|generated:N]
//         [--batch B] [--json out.json]
//
// Source: ICT identity 000 (full head, 26,719 vertices, 52,220 triangles);
// target: ICT's generic head with 5 examples (jawOpen, eyeBlink_L,
// mouthSmile_L, mouthPucker, browInnerUp_L). "arkit": ICT's 57 expressions (the
// 53 ARKit-style shapes of ICT-FaceKit and 4 extras). "generated:N": N random
// sparse mixes of them (3 to 6 shapes, weights in [0.2, 1]), seeded, the kind
// of input a capture sequence gives.
#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "compute/backend_choice.h"
#include "host/core/atomic_file.h"
#include "host/io/blendshape_io.h"
#include "host/method/pipeline.h"
#include "host/method/target_model.h"
#include "tools/cli.h"

namespace ks = keysmith;
using Clock = std::chrono::steady_clock;

namespace {

double peak_rss_mib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

ks::BlendshapeSet generated(const ks::BlendshapeSet& base, int count) {
  std::mt19937 rng(2026);
  std::uniform_int_distribution<int> how_many(3, 6), which(0, base.shape_count() - 1);
  std::uniform_real_distribution<double> weight(0.2, 1.0);
  ks::BlendshapeSet out;
  out.neutral = base.neutral;
  for (int k = 0; k < count; ++k) {
    Eigen::MatrixXd X = base.neutral.V;
    for (int j = how_many(rng); j > 0; --j)
      X += weight(rng) * (base.shapes[static_cast<size_t>(which(rng))] - base.neutral.V);
    out.names.push_back("frame_" + std::to_string(k));
    out.shapes.push_back(std::move(X));
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const auto o = ks::cli::parse(argc, argv, 1, {"data", "backend", "shapes", "batch", "json"});
    const std::string data = o.get("data").value_or("../shared/data");
    const std::string backend_name = o.get("backend").value_or("cpu");
    const std::string shapes = o.get("shapes").value_or("arkit");
    ks::JobOptions job;
    if (auto b = o.get_int("batch", 1)) job.batch_size = *b;
    job.examples = {"jawOpen", "eyeBlink_L", "mouthSmile_L", "mouthPucker", "browInnerUp_L"};

    const std::string source_path = data + "/ict/ict_identity000.glb", target_path = data + "/ict/ict.glb";
    ks::BlendshapeSet source = ks::read_gltf(source_path);
    const ks::BlendshapeSet full_target = ks::read_gltf(target_path);
    ks::BlendshapeSet target;  // the generic head with only the 5 examples
    target.neutral = full_target.neutral;
    for (const auto& name : job.examples) {
      target.names.push_back(name);
      target.shapes.push_back(full_target.shapes[static_cast<size_t>(full_target.find(name))]);
    }
    if (shapes.rfind("generated:", 0) == 0) {
      ks::BlendshapeSet mixes = generated(source, std::stoi(shapes.substr(10)));
      // Keep the 5 training expressions so the examples still pair.
      for (const auto& name : job.examples) {
        mixes.names.push_back(name);
        mixes.shapes.push_back(source.shapes[static_cast<size_t>(source.find(name))]);
      }
      source = std::move(mixes);
    } else if (shapes != "arkit") {
      throw ks::cli::UsageError("--shapes must be arkit or generated:N");
    }
    const auto names = ks::match_names(source.names, target.names, std::nullopt);

    std::vector<std::string> notes;
    std::unique_ptr<ks::KernelBackend> backend = ks::select_backend(ks::parse_backend_choice(backend_name), "", notes);
    for (const std::string& note : notes) std::printf("note: %s\n", note.c_str());

    nlohmann::json report;
    report["backend"] = backend->name();
    report["shapes"] = source.shape_count();
    report["target_vertices"] = target.vertex_count();
    report["target_triangles"] = target.triangle_count();
    report["batch"] = job.batch_size;
    std::printf("backend %s, %d shapes onto %d vertices / %d triangles, batch %d\n", backend->name().c_str(),
                source.shape_count(), target.vertex_count(), target.triangle_count(), job.batch_size);

    for (const std::string command : {"transfer", "retarget"}) {
      const auto start = Clock::now();
      const ks::JobResult r =
          command == std::string("transfer")
              ? ks::run_transfer(source, source_path, target, target_path, names, nullptr, *backend, job)
              : ks::run_retarget(source, source_path, target, target_path, names, nullptr, nullptr, *backend, job);
      const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
      std::printf("%s: %.3f s, %.1f shapes/s, %d failed\n", command.c_str(), seconds, source.shape_count() / seconds,
                  r.failed_count());
      nlohmann::json stages = nlohmann::json::object();
      for (const auto& [stage, s] : r.timings) {
        std::printf("  %-18s %8.3f s  %6.2f ms/shape\n", stage.c_str(), s, 1000.0 * s / source.shape_count());
        stages[stage] = s;
      }
      report[command] = {
          {"seconds", seconds}, {"shapes_per_second", source.shape_count() / seconds}, {"stages", stages}};
    }

    // The floor: two back-substitutions per shape on the factored target system.
    const ks::TargetModel tm = ks::prepare_target(target);
    Eigen::MatrixXd rhs = Eigen::MatrixXd::Random(tm.weld.welded_count(), 3);
    const int solves = std::min(200, 2 * source.shape_count());
    const auto start = Clock::now();
    double guard = 0;
    for (int k = 0; k < solves; ++k) guard += tm.identity_system->solve(rhs)(0, 0);
    const double per_solve = std::chrono::duration<double>(Clock::now() - start).count() / solves;
    std::printf("floor: %.2f ms per back-substitution (3 columns), %.1f shapes/s for two per shape%s\n",
                1000 * per_solve, 1.0 / (2 * per_solve), guard == 0.123456 ? " " : "");
    std::printf("peak memory: %.0f MiB\n", peak_rss_mib());
    report["floor_ms_per_solve"] = 1000 * per_solve;
    report["floor_shapes_per_second"] = 1.0 / (2 * per_solve);
    report["peak_rss_mib"] = peak_rss_mib();
    if (auto j = o.get("json")) ks::write_text_atomically(*j, report.dump(2) + "\n");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
}
