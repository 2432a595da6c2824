// keysmith transfer / retarget: the method's two jobs over a kernel backend.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>

#include "compute/backend_choice.h"
#include "compute/math/parallel_for.h"
#include "host/analysis/report.h"
#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "host/io/glb_writer.h"
#include "host/io/markers.h"
#include "host/io/pairs.h"
#include "host/io/regions.h"
#include "host/io/shape_source.h"
#include "host/method/correspondence/correspondence_cache.h"
#include "host/method/pipeline.h"
#include "tools/cli.h"
#include "tools/exit_code.h"

namespace keysmith::cli {

namespace ks = keysmith;

namespace {

// Where a job's results go: the output GLB and, with --report, the report,
// both written as results arrive; a failed shape's error line goes to stderr
// at once.
class JobSink final : public ks::ResultSink {
 public:
  // `names`: the shapes the job may write, for the GLB's reservation.
  JobSink(const std::string& out_path, const ks::Mesh& neutral, const std::vector<std::string>& names,
          const std::optional<std::string>& report_path, std::string source_path)
      : glb_(out_path, neutral, ks::GlbWriter::json_reserve_for(neutral.V.rows(), names)),
        source_path_(std::move(source_path)) {
    if (report_path) report_.emplace(*report_path);
  }

  // The shape's float32 delta and its dense-or-sparse form, on the job's
  // threads; add() then only appends it.
  void prepare(ks::ShapeResult& shape) const override {
    shape.prepared = std::make_shared<ks::GlbWriter::Prepared>(glb_.prepare(shape.name, shape.X, shape.sequence));
  }

  void add(ks::ShapeResult&& shape) override {
    if (shape.status == ks::ShapeStatus::ok && shape.prepared)
      glb_.add(std::move(*std::static_pointer_cast<ks::GlbWriter::Prepared>(shape.prepared)));
    else if (shape.status == ks::ShapeStatus::ok)
      glb_.add(shape.name, shape.X);
    else
      std::fprintf(stderr, "error: %s: shape '%s' failed: %s\n", source_path_.c_str(), shape.source_name.c_str(),
                   shape.error.c_str());
    if (report_) report_->add(shape);
  }

  void finish(const ks::JobResult& result) {
    glb_.finish();
    if (report_) report_->finish(result);
  }

 private:
  ks::GlbWriter glb_;
  std::optional<ks::JobReportWriter> report_;
  std::string source_path_;
};

int run_job(const std::string& command, int argc, char** argv) {
  std::set<std::string> allowed = {"source", "target",  "out",    "pairs",  "markers", "correspondence",
                                   "only",   "backend", "device", "report", "batch",   "threads"};
  if (command == "retarget")
    allowed.insert({"regions", "region-count", "weights", "examples", "soft-border", "mirror"});
  const Options o = parse(argc, argv, 2, allowed,
                          command == "retarget" ? std::set<std::string>{"no-mirror"} : std::set<std::string>{});
  if (!o.positional.empty()) throw UsageError(command + " takes no positional argument '" + o.positional[0] + "'");
  const std::string source_path = o.require("source"), target_path = o.require("target"), out_path = o.require("out");
  if (std::filesystem::path(out_path).extension() != ".glb") throw UsageError("--out must name a .glb file");
  if (o.get("correspondence") && !o.get("markers"))
    throw UsageError("--correspondence needs --markers (the saved file is checked against them)");
  ks::JobOptions job;
  if (auto only = o.get("only")) job.only = split_list(*only);
  if (auto examples = o.get("examples")) job.examples = split_list(*examples);
  if (auto count = o.get_int("region-count", 1)) job.automatic_region_count = *count;
  if (auto soft = o.get_number("soft-border", 0.0)) job.soft_border = *soft;
  if (auto batch = o.get_int("batch", 1)) job.batch_size = *batch;
  if (auto threads = o.get_int("threads", 1)) ks::ThreadPool::instance().set_threads(*threads);
  if (o.has("no-mirror") && o.get("mirror")) throw UsageError("give --mirror or --no-mirror, not both");
  if (o.has("no-mirror")) job.mirror = ks::MirrorUse::off;
  if (auto m = o.get("mirror")) {
    try {
      job.mirror = ks::parse_mirror_use(*m);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
  }
  if (auto w = o.get("weights")) {
    try {
      job.weight_solve = ks::parse_weight_solve(*w);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
  }

  // The source is read shape by shape as the batches need it; the target (the
  // artist's examples) at once.
  const std::unique_ptr<ks::ShapeSource> source = ks::open_shape_source(source_path);
  const ks::BlendshapeSet target = ks::read_blendshape_set(target_path);
  std::optional<std::vector<ks::NamePair>> explicit_pairs;
  const std::string pairs_path = o.get("pairs").value_or("");
  if (!pairs_path.empty()) explicit_pairs = ks::read_pairs(pairs_path);
  const auto names = ks::match_names(source->names(), target.names, explicit_pairs, pairs_path);

  // Characters of different topology: the marker-driven correspondence,
  // loaded from --correspondence when it was saved for this pair, else solved
  // (and saved there).
  std::optional<ks::ResolvedCorrespondence> correspondence;
  if (auto markers_path = o.get("markers")) {
    const auto markers = ks::read_markers(*markers_path, source->vertex_count(), target.vertex_count());
    correspondence = ks::load_or_solve_correspondence(o.get("correspondence").value_or(""), source->neutral(),
                                                      target.neutral, markers, *markers_path);
  }
  const ks::Correspondence* given = correspondence ? &correspondence->correspondence : nullptr;

  std::vector<std::string> backend_notes;
  ks::BackendChoice choice;
  try {
    choice = ks::parse_backend_choice(o.get("backend").value_or("auto"));
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  auto backend = ks::select_backend(choice, o.get("device").value_or(""), backend_notes);

  // Results are written as their batches finish: the GLB's binary part and
  // the report's entries stream to temporary files beside them, which become
  // the outputs only when the job completes.
  JobSink sink(out_path, target.neutral, job.only.empty() ? source->names() : job.only, o.get("report"), source_path);
  ks::JobResult result;
  if (command == "transfer") {
    result = ks::run_transfer(*source, target, target_path, names, given, *backend, job, &sink);
  } else {
    // --regions FILE, --regions one (the whole mesh), or automatic regions.
    std::optional<ks::Regions> regions;
    if (auto r = o.get("regions"))
      regions = *r == "one" ? ks::single_region(target.triangle_count())
                            : ks::read_regions(*r, target.neutral.F, target.vertex_count());
    result = ks::run_retarget(*source, target, target_path, names, regions ? &*regions : nullptr, given, *backend, job,
                              &sink);
  }
  result.notes.insert(result.notes.begin(), backend_notes.begin(), backend_notes.end());
  if (correspondence) {
    result.notes.push_back(correspondence->note);
    for (const std::string& line : ks::quality_notes(correspondence->quality)) result.notes.push_back(line);
  }

  const int failed = result.failed_count();
  if (result.shape_count > 0 && failed == result.shape_count)
    throw ks::NumericalError("every shape failed; nothing written");
  const auto start = std::chrono::steady_clock::now();
  sink.finish(result);
  result.timings.emplace_back("write", std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());

  std::printf("%s: %d shapes written to %s (%d failed) with the %s backend\n", command.c_str(),
              result.shape_count - failed, out_path.c_str(), failed, result.backend.c_str());
  for (const std::string& note : result.notes) std::printf("  note: %s\n", note.c_str());
  return failed > 0 ? static_cast<int>(ExitCode::partial) : 0;
}

}  // namespace

int cmd_transfer(int argc, char** argv) { return run_job("transfer", argc, argv); }
int cmd_retarget(int argc, char** argv) { return run_job("retarget", argc, argv); }

}  // namespace keysmith::cli
