// bench: speed and memory of transfer and retarget on a real, large target,
// per backend, with the floor the rest should approach timed in the same run:
// the two Poisson back-substitutions every retargeted shape needs (transfer,
// then retarget). One job per process, so the peak memory printed is that
// job's; scripts/bench.sh runs the matrix of BENCHMARKS.md.
//
//   bench [--data data] [--backend auto|cpu|vulkan|reference]
//         [--shapes arkit|generated:N] [--command transfer|retarget|both]
//         [--batch B] [--out DIR] [--json out.json]
//
// Source: ICT identity 000 (full head, 26,719 vertices, 52,220 triangles);
// target: ICT's generic head with 5 examples (jawOpen, eyeBlink_L,
// mouthSmile_L, mouthPucker, browInnerUp_L). "arkit": ICT's 57 expressions.
// "generated:N": N seeded random sparse mixes of them (3 to 6 shapes, weights
// in [0.2, 1]), the kind of input a capture sequence gives, made one at a time
// as the job reads them, plus the 5 training expressions. Every result is
// written to a GLB in --out (default: a temporary folder, removed after), as
// `keysmith retarget` writes it.
#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "compute/backend_choice.h"
#include "host/core/atomic_file.h"
#include "host/core/huge_pages.h"
#include "host/io/blendshape_io.h"
#include "host/io/glb_writer.h"
#include "host/io/shape_source.h"
#include "host/method/pipeline.h"
#include "host/method/target_model.h"
#include "tools/cli.h"

namespace ks = keysmith;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

// bench's options, in keysmith's table form (tools/commands.h).
ks::cli::CommandSpec bench_spec() {
  ks::cli::CommandSpec c;
  c.program = "bench";
  c.synopsis = "[options]";
  c.summary =
      "Speed and memory of transfer and retarget on ICT-FaceKit's full head with 5 training\n"
      "examples, and the floor (one back-substitution of the factored system) timed in the\n"
      "same run.";
  c.options = {
      {"data", "DIR", "the characters' folder with ict/ (default: data/ of the repository)"},
      {"backend", "auto|cpu|vulkan|reference", "where the kernels run, as keysmith --backend (default auto)"},
      {"shapes", "arkit|generated:N",
       "arkit: ICT's 57 expressions (default); generated:N: N seeded random\n"
       "mixes of them plus the 5 training expressions"},
      {"command", "transfer|retarget|both", "which jobs to time (default both)"},
      {"batch", "B", "shapes per kernel batch (default 32)"},
      {"correction", "amplitude|mapping|both", "what retarget learns, as keysmith --correction (default amplitude)"},
      {"pose-space", "S", "the mappings' pose-space share, as keysmith --pose-space (default 0.5)"},
      {"regions", "one|auto",
       "retarget's regions, as keysmith --regions: one region (default) or\n"
       "18 automatic regions with soft borders"},
      {"out", "DIR", "folder for the output GLBs (default: a temporary one, removed)"},
      {"json", "FILE", "the measurements as JSON"},
      {"no-normals", "",
       "write the GLBs without normals (as keysmith --no-normals; normals are\n"
       "also left out, as keysmith does, where they could pass 4 GiB)"},
  };
  c.notes = "scripts/bench.sh runs the matrix of BENCHMARKS.md.\n";
  return c;
}

double peak_rss_mib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

double seconds_since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

// Mixes of a base set's expressions, made when read: shape k depends on k
// alone (its own seeded generator), so any thread may read any shape, and
// nothing is held but the base set. The last shapes are the base set's
// `kept` expressions themselves, so the training examples still pair.
class GeneratedSource final : public ks::ShapeSource {
 public:
  GeneratedSource(const ks::BlendshapeSet& base, int count, const std::vector<std::string>& kept)
      : base_(base), path_("generated:" + std::to_string(count)), count_(count) {
    for (int k = 0; k < count; ++k) names_.push_back("frame_" + std::to_string(k));
    for (const std::string& name : kept) {
      names_.push_back(name);
      kept_.push_back(base.find(name));
    }
  }
  const std::string& path() const override { return path_; }
  const ks::Mesh& neutral() const override { return base_.neutral; }
  const std::vector<std::string>& names() const override { return names_; }
  Eigen::MatrixXd shape(int k) const override {
    if (k >= count_) return base_.shapes[static_cast<size_t>(kept_[static_cast<size_t>(k - count_)])];
    std::mt19937 rng(2026u + static_cast<unsigned>(k));
    std::uniform_int_distribution<int> how_many(3, 6), which(0, base_.shape_count() - 1);
    std::uniform_real_distribution<double> weight(0.2, 1.0);
    Eigen::MatrixXd X = base_.neutral.V;
    for (int j = how_many(rng); j > 0; --j) {
      const double w = weight(rng);
      X += w * (base_.shapes[static_cast<size_t>(which(rng))] - base_.neutral.V);
    }
    return X;
  }

 private:
  const ks::BlendshapeSet& base_;
  std::string path_;
  int count_;
  std::vector<std::string> names_;
  std::vector<int> kept_;
};

// Writes results as `keysmith` does: a streamed GLB.
class GlbSink final : public ks::ResultSink {
 public:
  GlbSink(const std::string& path, const ks::Mesh& neutral, const std::vector<std::string>& names, bool normals)
      : glb_(path, neutral, storage(neutral, names, normals)) {}
  void prepare(ks::ShapeResult& shape) const override {
    shape.prepared = std::make_shared<ks::GlbWriter::Prepared>(glb_.prepare(shape.name, shape.X, shape.sequence));
  }
  void add(ks::ShapeResult&& shape) override {
    if (shape.status == ks::ShapeStatus::ok)
      glb_.add(std::move(*std::static_pointer_cast<ks::GlbWriter::Prepared>(shape.prepared)));
  }
  void finish() { glb_.finish(); }

  // As the job runner decides it (host/api/job_runner.cpp).
  static ks::GlbWriter::Storage storage(const ks::Mesh& neutral, const std::vector<std::string>& names, bool normals) {
    size_t longest = 0;
    for (const std::string& name : names) longest = std::max(longest, name.size());
    ks::GlbWriter::Storage s;
    s.reserve_json = ks::GlbWriter::json_reserve_for(neutral.V.rows(), names);
    s.normals = normals && ks::GlbWriter::normals_fit(neutral.V.rows(), neutral.F.rows(), names.size(), longest);
    return s;
  }
  bool normals() const { return glb_.writes_normals(); }

 private:
  ks::GlbWriter glb_;
};

// The floor of a job's speed, printed and put in `report`: two
// back-substitutions per shape on the factored target system, one 3-column
// solve at a time (Eigen's), and the same through the batched displacement
// solve the jobs use.
void measure_floor(const ks::BlendshapeSet& target, nlohmann::json& report) {
  const ks::TargetModel tm = ks::prepare_target(target);
  const Eigen::MatrixXd rhs = Eigen::MatrixXd::Random(tm.weld.welded_count(), 3);
  const int solves = 100;
  auto t0 = Clock::now();
  double guard = 0;
  for (int k = 0; k < solves; ++k) guard += tm.identity_system->solve(rhs)(0, 0);
  const double per_solve = seconds_since(t0) / solves;
  std::vector<Eigen::MatrixXd> batch(64, rhs);
  t0 = Clock::now();
  tm.identity_system->solve_displacements(batch);
  const double per_batched = seconds_since(t0) / 64;
  std::printf("floor: %.2f ms per back-substitution (3 columns, one core), %.1f shapes/s for two per shape%s\n",
              1000 * per_solve, 1.0 / (2 * per_solve), guard == 0.123456 ? " " : "");
  std::printf("batched back-substitution: %.2f ms per shape's 3 columns (one core, 8 shapes a pass)\n",
              1000 * per_batched);
  report["floor_ms_per_solve"] = 1000 * per_solve;
  report["floor_shapes_per_second"] = 1.0 / (2 * per_solve);
  report["batched_ms_per_solve"] = 1000 * per_batched;
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i)
    if (std::string(argv[i]) == "--help" || std::string(argv[i]) == "-h") {
      std::fputs(ks::cli::command_help(bench_spec()).c_str(), stdout);
      return 0;
    }
  ks::restart_with_huge_pages(argv);  // as keysmith does (host/core/huge_pages.h)
  ks::keep_freed_memory();
  try {
    const auto o = ks::cli::parse(argc, argv, 1, bench_spec());
    const std::string data = o.get("data").value_or(KEYSMITH_DATA_DIR);
    const std::string shapes = o.get("shapes").value_or("arkit");
    const std::string which = o.get("command").value_or("both");
    if (which != "transfer" && which != "retarget" && which != "both")
      throw ks::cli::UsageError("--command must be transfer, retarget or both");
    ks::JobOptions job;
    if (auto b = o.get_int("batch", 1, 1024)) job.batch_size = *b;  // as keysmith's --batch
    try {
      job.correction = ks::parse_correction(o.get("correction").value_or("amplitude"));
    } catch (const std::invalid_argument& e) {
      throw ks::cli::UsageError(e.what());
    }
    if (auto share = o.get_number("pose-space", 0.0, 1.0)) job.pose_space_share = *share;
    const std::string regions = o.get("regions").value_or("one");
    if (!ks::cli::is_region_keyword(regions)) throw ks::cli::UsageError("--regions must be one or auto");
    job.automatic_regions = regions == "auto";
    job.examples = {"jawOpen", "eyeBlink_L", "mouthSmile_L", "mouthPucker", "browInnerUp_L"};

    const auto start = Clock::now();
    const std::string source_path = data + "/ict/ict_identity000.glb", target_path = data + "/ict/ict.glb";
    const ks::BlendshapeSet base = ks::read_gltf(source_path);
    const ks::BlendshapeSet full_target = ks::read_gltf(target_path);
    ks::BlendshapeSet target;  // the generic head with only the 5 examples
    target.neutral = full_target.neutral;
    for (const auto& name : job.examples) {
      target.names.push_back(name);
      target.shapes.push_back(full_target.shapes[static_cast<size_t>(full_target.find(name))]);
    }
    std::unique_ptr<ks::ShapeSource> source;
    if (shapes.rfind("generated:", 0) == 0)
      source = std::make_unique<GeneratedSource>(base, std::stoi(shapes.substr(10)), job.examples);
    else if (shapes == "arkit")
      source = ks::memory_shape_source(base, source_path);
    else
      throw ks::cli::UsageError("--shapes must be arkit or generated:N");
    const auto names = ks::match_names(source->names(), target.names, std::nullopt);
    const double read_seconds = seconds_since(start);

    std::vector<std::string> notes;
    const auto backend = ks::select_backend(ks::parse_backend_choice(o.get("backend").value_or("auto")), "", notes);
    for (const std::string& note : notes) std::printf("note: %s\n", note.c_str());
    const bool own_out = !o.get("out");
    const fs::path out_dir =
        o.get("out").value_or((fs::temp_directory_path() / ("keysmith_bench_" + std::to_string(::getpid()))).string());
    fs::create_directories(out_dir);

    nlohmann::json report;
    report["backend"] = backend->name();
    report["huge_pages"] = ks::transparent_huge_pages();
    report["shapes"] = source->shape_count();
    report["target_vertices"] = target.vertex_count();
    report["target_triangles"] = target.triangle_count();
    report["batch"] = job.batch_size;
    report["correction"] = ks::to_string(job.correction);
    report["read_inputs_seconds"] = read_seconds;
    std::printf("backend %s, %d shapes onto %d vertices / %d triangles, batch %d, huge pages %s\n",
                backend->name().c_str(), source->shape_count(), target.vertex_count(), target.triangle_count(),
                job.batch_size, ks::transparent_huge_pages() ? "on" : "off");

    for (const std::string command : {"transfer", "retarget"}) {
      if (which != "both" && which != command) continue;
      const auto job_start = Clock::now();
      GlbSink sink((out_dir / (command + ".glb")).string(), target.neutral, source->names(), !o.has("no-normals"));
      const ks::JobResult r =
          command == "transfer"
              ? ks::run_transfer(*source, target, target_path, names, nullptr, *backend, job, &sink)
              : ks::run_retarget(*source, target, target_path, names, nullptr, nullptr, *backend, job, &sink);
      const auto write_start = Clock::now();
      sink.finish();
      const double write_seconds = seconds_since(write_start), seconds = seconds_since(job_start);
      const int n = r.shape_count;
      std::printf("%s: %.3f s, %.1f shapes/s, set-up %.3f s, %d failed, normals %s\n", command.c_str(), seconds,
                  n / seconds, r.setup_seconds, r.failed_count(), sink.normals() ? "written" : "not written");
      nlohmann::json stages = nlohmann::json::object();
      for (const auto& [stage, s] : r.timings) {
        std::printf("  %-18s %8.3f s  %6.2f ms/shape\n", stage.c_str(), s, 1000.0 * s / n);
        stages[stage] = s;
      }
      std::printf("  %-18s %8.3f s  %6.2f ms/shape\n", "write (finish)", write_seconds, 1000.0 * write_seconds / n);
      report[command] = {{"seconds", seconds},
                         {"shapes_per_second", n / seconds},
                         {"setup_seconds", r.setup_seconds},
                         {"finish_seconds", write_seconds},
                         {"normals", sink.normals()},
                         {"stages", stages}};
    }

    measure_floor(target, report);
    std::printf("peak memory: %.0f MiB\n", peak_rss_mib());
    report["peak_rss_mib"] = peak_rss_mib();
    if (auto j = o.get("json")) ks::write_text_atomically(*j, report.dump(2) + "\n");
    if (own_out) fs::remove_all(out_dir);
    return 0;
  } catch (...) {
    return ks::cli::report_current_error("bench");
  }
}
