// Running one job of `transfer` or `retarget` (tools/job_runner.h).
#include "tools/job_runner.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>

#include "compute/backend_choice.h"
#include "compute/math/parallel_for.h"
#include "host/io/obj_folder_writer.h"
#include "host/analysis/report.h"
#include "host/batch/fingerprint.h"
#include "host/batch/job_state.h"
#include "host/batch/output_writer.h"
#include "host/batch/shards.h"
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
#include "tools/progress.h"

namespace keysmith::cli {

namespace ks = keysmith;

// The largest --batch: memory grows with it (see plan_job).
constexpr int kMaxBatch = 1024;

namespace {

// Where a job's results go: the output (a GLB, or an OBJ folder) and, with
// --report, the report, both written as results arrive, and the job's resumable state (each
// finished shape's journal line after its batch); a failed shape's error line
// goes to stderr at once.
class JobSink final : public ks::ResultSink {
 public:
  JobSink(const std::string& out_path, const ks::Mesh& neutral, const ks::GlbWriter::Storage& storage,
          const std::optional<std::string>& report_path, std::string source_path, ks::JobState& state)
      : output_(ks::open_output(out_path, neutral, storage)), source_path_(std::move(source_path)), state_(state) {
    if (report_path) report_.emplace(*report_path, state.folder() + "/report-entries");
  }

  // Takes over what the interrupted run finished, as far as its data check
  // out; returns how many shapes (of the selection part, from its start)
  // need not be computed again. Their failures are reported again.
  size_t resume() {
    const std::vector<ks::JobState::Entry>& entries = state_.finished();
    const size_t taken = output_->resume(state_.output_records());
    size_t kept = 0, ok = 0;
    for (; kept < entries.size(); ++kept) {
      if (entries[kept].output && ok == taken) break;  // its data did not check out: redo from here
      if (entries[kept].output) ++ok;
    }
    unchecked_ = entries.size() - kept;
    state_.keep_first(kept);
    for (const ks::JobState::Entry& e : state_.finished()) {
      if (report_) report_->add_entry(e.report);
      if (!e.output) {
        ++resumed_failed_;
        error_lines_.push_back("error: " + one_line(e.error) + "\n");
      }
    }
    return kept;
  }
  int resumed_failed() const { return resumed_failed_; }
  // Shapes on record in the saved state whose data did not check out (a
  // torn last batch, or a damaged state): computed again.
  size_t unchecked() const { return unchecked_; }

  // From here on, progress and error lines go through `progress`.
  void start(Progress& progress) {
    progress_ = &progress;
    for (const std::string& line : error_lines_) progress_->print_line(line);
    progress_->advance(0, static_cast<size_t>(resumed_failed_));
  }

  // What writing the shape needs and nothing else (a GLB's float32 delta and
  // its dense-or-sparse form), on the job's threads; add() then only appends.
  void prepare(ks::ShapeResult& shape) const override {
    shape.prepared = output_->prepare(shape.name, shape.X, shape.sequence);
  }

  void add(ks::ShapeResult&& shape) override {
    ks::JobState::Entry entry;
    entry.name = shape.name;
    if (shape.status == ks::ShapeStatus::ok) {
      entry.output = output_->add(shape.name, shape.X, std::move(shape.prepared));
    } else {
      entry.error = source_path_ + ": shape '" + shape.source_name + "' failed: " + shape.error;
      const std::string line = "error: " + one_line(entry.error) + "\n";
      if (progress_)
        progress_->print_line(line);
      else
        std::fputs(line.c_str(), stderr);
      ++batch_failed_;
      if (shape.unreadable) ++unreadable_;
    }
    entry.report = ks::shape_report_entry(shape);
    if (report_) report_->add_entry(entry.report);
    state_.add(entry);
    ++batch_done_;
  }

  // The batch's data are written: its journal lines follow them.
  void end_batch() override {
    state_.flush();
    if (progress_) progress_->advance(batch_done_, batch_failed_);
    batch_done_ = batch_failed_ = 0;
  }

  // The report first, then the output: if the output cannot be written the
  // report goes again, so that a failure leaves neither.
  void finish(const ks::JobResult& result, const std::optional<std::string>& report_path) {
    if (report_) report_->finish(result);
    try {
      output_->finish();
    } catch (...) {
      if (report_path) {
        std::error_code ignored;
        std::filesystem::remove(*report_path, ignored);
      }
      throw;
    }
    state_.remove();
  }
  // Failed shapes whose input could not be read, of this run (not resumed ones).
  int unreadable() const { return unreadable_; }

 private:
  std::unique_ptr<ks::OutputWriter> output_;
  std::optional<ks::JobReportWriter> report_;
  std::string source_path_;
  ks::JobState& state_;
  Progress* progress_ = nullptr;
  std::vector<std::string> error_lines_;
  int resumed_failed_ = 0, unreadable_ = 0;
  size_t unchecked_ = 0;
  size_t batch_done_ = 0, batch_failed_ = 0;
};

// Refuses, before any work, outputs that could not be written or would
// overwrite an input: a missing folder, a folder where a file goes, the
// source itself, an OBJ folder output over a folder keysmith did not write. Found at the end, they would cost the whole job.
void check_output_paths(const JobSpec& spec) {
  namespace fs = std::filesystem;
  const Options& o = spec.options;
  std::vector<std::pair<std::string, std::string>> outputs = {{"--out", spec.out}};
  if (auto report = o.get("report")) outputs.emplace_back("--report", *report);
  std::vector<std::pair<std::string, std::string>> inputs = {{"--source", spec.source}, {"--target", spec.target}};
  for (const char* option : {"markers", "pairs", "regions", "correspondence"})
    if (auto path = o.get(option)) inputs.emplace_back(std::string("--") + option, *path);
  for (const auto& [option, path] : outputs) {
    std::error_code ec;
    const fs::path parent = fs::absolute(path, ec).parent_path();
    if (!fs::is_directory(parent, ec))
      throw ks::InputError(path + ": cannot write " + option + ": the folder " + parent.string() + " does not exist");
    const bool glb_out = option != "--out" || ks::is_glb_output(path);
    if (glb_out && fs::is_directory(path, ec))
      throw ks::InputError(path + ": cannot write " + option + ": it is a folder");
    // An OBJ folder output replaces its folder: never the current folder or
    // one above it (which cannot be renamed), only an empty one or
    // keysmith's own earlier output, never a folder of other files.
    if (!glb_out) {
      fs::path folder = fs::absolute(path, ec).lexically_normal();
      if (folder.filename().empty()) folder = folder.parent_path();  // "." and ".." normalise to "dir/"
      const fs::path here = fs::current_path(ec);
      const auto [end, rest] = std::mismatch(folder.begin(), folder.end(), here.begin(), here.end());
      if (end == folder.end())
        throw ks::InputError(path + ": cannot write " + option +
                             ": it is the current folder or one above it; give the OBJ folder a name of its own");
    }
    if (std::string why; !glb_out && !ks::obj_folder_replaceable(path, why))
      throw ks::InputError(path + ": cannot write " + option + ": " + why +
                           "; give a new or empty folder (keysmith replaces only its own OBJ folder output)");
    for (const auto& [input_option, input] : inputs)
      if (fs::exists(path, ec) && fs::exists(input, ec) && fs::equivalent(path, input, ec))
        throw ks::InputError(path + ": " + option + " names the " + input_option +
                             " input; keysmith never overwrites its inputs");
  }
  if (outputs.size() == 2) {
    const std::string &out = outputs[0].second, &report = outputs[1].second;
    std::error_code ec;
    const bool same = fs::absolute(out, ec).lexically_normal() == fs::absolute(report, ec).lexically_normal() ||
                      (fs::exists(out, ec) && fs::exists(report, ec) && fs::equivalent(out, report, ec));
    if (same) throw ks::InputError(report + ": --report and --out name the same file");
  }
}

}  // namespace

// What the output depends on (host/batch/fingerprint.h): the program, the
// input files' contents, the options that change results and the backend
// that computes them (its name says which device). Not: --out, --report,
// --batch and --threads (the bytes do not depend on them:
// tests/tools/test_memory.cpp), --correspondence (a cache whose numbers
// round-trip exactly), --device, --quiet, --verbose, --resume, --shard.
ks::Fingerprint job_fingerprint(const std::string& command, const Options& o, const std::string& backend) {
  ks::Fingerprint f;
  f.add_value("command", command);
  f.add_file("keysmith program", "/proc/self/exe");
  f.add_value("backend", backend);
  f.add_file("source", o.require("source"));
  f.add_file("target", o.require("target"));
  for (const char* file : {"markers", "pairs"})
    if (auto path = o.get(file)) f.add_file(std::string("--") + file, *path);
  if (auto r = o.get("regions")) {
    if (is_region_keyword(*r))
      f.add_value("--regions", *r);
    else
      f.add_file("--regions", *r);
  }
  for (const char* value : {"only", "examples", "region-count", "weights", "soft-border", "pose-space", "mirror",
                            "source-mesh", "target-mesh", "keep-rest"})
    f.add_value(std::string("--") + value, o.get(value).value_or(""));
  f.add_value("--no-mirror", o.has("no-mirror") ? "yes" : "no");
  f.add_value("--no-normals", o.has("no-normals") ? "yes" : "no");
  return f;
}

ks::Fingerprint job_state_fingerprint(const JobSpec& spec, const std::string& backend) {
  ks::Fingerprint f = job_fingerprint(spec.command, spec.options, backend);
  if (spec.shard) f.add_value("--shard", *spec.options.get("shard"));
  return f;
}

JobSpec plan_job(const std::string& command, const Options& o) {
  JobSpec spec;
  spec.command = command;
  spec.options = o;
  if (!o.positional.empty()) throw UsageError(command + " takes no positional argument '" + o.positional[0] + "'");
  spec.source = o.require("source");
  spec.target = o.require("target");
  spec.out = o.require("out");
  // "objs/" is the OBJ folder objs: its staging folder and state go beside it.
  while (spec.out.size() > 1 && spec.out.back() == '/') spec.out.pop_back();
  // A .glb, or an OBJ folder for sets too large to be useful as one file.
  const std::string extension = std::filesystem::path(spec.out).extension().string();
  if (!ks::is_glb_output(spec.out) && !extension.empty())
    throw UsageError("--out must name a .glb file or a folder (for OBJ files), not '" + spec.out + "'");
  if (o.get("correspondence") && !o.get("markers"))
    throw UsageError("--correspondence needs --markers (the saved file is checked against them)");
  ks::JobOptions& job = spec.job;
  if (auto only = o.get("only")) job.only = split_list(*only);
  if (auto examples = o.get("examples")) job.examples = split_list(*examples);
  if (auto count = o.get_int("region-count", 1)) job.automatic_region_count = *count;
  if (auto soft = o.get_number("soft-border", 0.0)) job.soft_border = *soft;
  // Without --regions, one region; --regions auto, or a count or border
  // width of automatic regions, asks for automatic regions.
  const std::optional<std::string> regions = o.get("regions");
  job.automatic_regions = regions ? *regions == "auto" : o.get("region-count") || o.get("soft-border");
  if (auto share = o.get_number("pose-space", 0.0, 1.0)) job.pose_space_share = *share;
  if (auto keep = o.get_number("keep-rest", 0.0, 1.0)) spec.correspondence.keep_rest_distance = *keep;
  // A job holds a few batches (about 150 bytes per triangle per shape each):
  // 1,024 full heads is some 8 GB, past any gain in speed (BENCHMARKS.md).
  if (auto batch = o.get_int("batch", 1, kMaxBatch)) job.batch_size = *batch;
  spec.threads = o.get_int("threads", 1, static_cast<int>(ks::max_threads()));  // a shared machine (parallel_for.h)
  if (auto text = o.get("shard")) {
    try {
      spec.shard = ks::parse_shard(*text);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
  }
  if (spec.shard && !ks::is_glb_output(spec.out))
    throw UsageError("--shard writes GLB parts for `keysmith merge`: give a .glb --out");
  spec.quiet = o.has("quiet");
  if (spec.quiet && o.has("verbose")) throw UsageError("give --quiet or --verbose, not both");
  spec.resume = o.has("resume");
  if (o.has("no-mirror") && o.get("mirror")) throw UsageError("give --mirror or --no-mirror, not both");
  if (o.has("no-mirror")) job.mirror = ks::MirrorUse::off;
  try {
    if (auto m = o.get("mirror")) job.mirror = ks::parse_mirror_use(*m);
    if (auto w = o.get("weights")) job.weight_solve = ks::parse_weight_solve(*w);
    spec.backend = ks::parse_backend_choice(o.get("backend").value_or("auto"));
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  return spec;
}

const SharedWork::Target& SharedWork::load_target(const std::string& path, const std::string& mesh) {
  std::unique_ptr<Target>& t = targets_[std::filesystem::absolute(path).lexically_normal().string() + "\n" + mesh];
  if (!t) {
    // Kept only once read and prepared: a job that fails here leaves nothing
    // half-made for the next job onto the same target.
    auto fresh = std::make_unique<Target>();
    const std::unique_ptr<ks::ShapeSource> source = ks::open_shape_source(path, mesh);
    fresh->set = ks::read_all_shapes(*source);
    if (source->scene()) fresh->scene = *source->scene();
    fresh->model = ks::prepare_target(fresh->set);
    t = std::move(fresh);
  }
  return *t;
}

const ks::TargetModel& SharedWork::target(const std::string& path, const std::string& mesh) {
  return load_target(path, mesh).model;
}

const ks::SceneContext* SharedWork::target_scene(const std::string& path, const std::string& mesh) {
  const Target& t = load_target(path, mesh);
  return t.scene ? &*t.scene : nullptr;
}

const ks::ResolvedCorrespondence& SharedWork::correspondence(
    const std::string& cache_path, const ks::Mesh& source, const std::string& source_path,
    const std::string& target_path, const std::string& markers_path, const std::string& source_mesh,
    const std::string& target_mesh, const ks::CorrespondenceOptions& options) {
  const auto key = [](const std::string& p) { return std::filesystem::absolute(p).lexically_normal().string(); };
  std::unique_ptr<ks::ResolvedCorrespondence>& c =
      correspondences_[key(source_path) + "\n" + source_mesh + "\n" + key(target_path) + "\n" + target_mesh + "\n" +
                       key(markers_path) + "\n" + std::to_string(options.keep_rest_distance)];
  if (!c) {
    const ks::BlendshapeSet& target_set = *target(target_path, target_mesh).set;
    const auto markers = ks::read_markers(markers_path, static_cast<int>(source.V.rows()), target_set.vertex_count());
    auto fresh = std::make_unique<ks::ResolvedCorrespondence>(
        ks::load_or_solve_correspondence(cache_path, source, target_set.neutral, markers, markers_path, options));
    c = std::move(fresh);
  }
  return *c;
}

ks::KernelBackend& SharedWork::backend(ks::BackendChoice choice, const std::string& device,
                                       std::vector<std::string>& notes) {
  Backend& b = backends_[std::to_string(static_cast<int>(choice)) + "\n" + device];
  if (!b.backend) {
    std::vector<std::string> setup_notes;
    b.backend = ks::select_backend(choice, device, setup_notes);
    b.notes = std::move(setup_notes);
  }
  notes.insert(notes.end(), b.notes.begin(), b.notes.end());
  return *b.backend;
}

namespace {

// A job that stops before a finished shape is on record (bad input found
// late, a full disk at once) leaves no state behind: there is nothing to
// resume. One that stops later keeps it, and says so.
struct DropEmptyState {
  ks::JobState& state;
  ~DropEmptyState() {
    if (!state.has_entries())
      state.remove();
    else if (std::uncaught_exceptions() > 0)
      std::fprintf(stderr, "note: the shapes finished so far are kept in %s/ for --resume\n",
                   one_line(state.folder()).c_str());
  }
};

// How the output is stored: the JSON reservation (the shard's, with the whole
// run's in its stamp), the state folder's data file, normals, the shard's
// stamp and the target's context. Normals unless asked not to, or unless the
// whole run's shapes could pass the GLB's 4 GiB with them (decided on the
// counts alone, so that every shard of a run decides alike; `normals_note`
// says so then).
ks::GlbWriter::Storage output_storage(const JobSpec& spec, const ks::BlendshapeSet& target,
                                      const std::vector<std::string>& outputs, const ks::ShapeRange& part,
                                      const ks::Fingerprint& run, const std::string& data_path,
                                      const ks::SceneContext* target_scene, std::string& normals_note) {
  ks::GlbWriter::Storage storage;
  const std::uint64_t whole_reserve = ks::GlbWriter::json_reserve_for(target.vertex_count(), outputs);
  storage.reserve_json =
      spec.shard ? ks::GlbWriter::json_reserve_for(
                       target.vertex_count(), std::vector<std::string>(outputs.begin() + static_cast<long>(part.begin),
                                                                       outputs.begin() + static_cast<long>(part.end)))
                 : whole_reserve;
  storage.data_path = data_path;
  size_t longest_name = 0;
  for (const std::string& name : outputs) longest_name = std::max(longest_name, name.size());
  const bool wanted = ks::is_glb_output(spec.out) && !spec.options.has("no-normals");
  const bool fit =
      ks::GlbWriter::normals_fit(target.vertex_count(), target.triangle_count(), outputs.size(), longest_name);
  storage.normals = wanted && fit;
  if (wanted && !fit)
    normals_note = "no normals written: " + std::to_string(outputs.size()) + " shapes of " +
                   std::to_string(target.vertex_count()) +
                   " vertices with their normals could pass the 4 GiB a GLB holds (--shard splits a run)";
  if (spec.shard) {
    storage.asset_extras = ks::shard_extras({run.id(), *spec.shard, outputs.size(), whole_reserve, storage.normals});
    storage.sealed = true;  // merge checks that each part is the file written (glb_writer.h, check_seal)
  }
  if (target_scene) storage.scene = *target_scene;
  return storage;
}

// The options as given, a JSON object for the report (flags as true).
std::string options_json(const Options& o) {
  nlohmann::json options = nlohmann::json::object();
  for (const auto& [name, value] : o.values) options[name] = value;
  for (const std::string& flag : o.flags) options[flag] = true;
  return options.dump();
}

// The summary on stdout; warnings, notes and (--verbose) stage times on
// stderr, so that stdout holds only the summary.
void print_summary(const JobSpec& spec, const ks::JobResult& result, int failed,
                   const std::vector<std::string>& warnings) {
  std::printf("%s: %d shapes written to %s (%d failed) with the %s backend\n", spec.command.c_str(),
              result.shape_count - failed, spec.out.c_str(), failed, result.backend.c_str());
  std::fflush(stdout);
  for (const std::string& warning : warnings) std::fprintf(stderr, "warning: %s\n", one_line(warning).c_str());
  for (const std::string& warning : result.warnings) std::fprintf(stderr, "warning: %s\n", one_line(warning).c_str());
  for (const std::string& note : result.notes) std::fprintf(stderr, "note: %s\n", one_line(note).c_str());
  if (spec.options.has("verbose")) {
    std::fprintf(stderr, "time: set-up %.3f s\n", result.setup_seconds);
    for (const auto& [stage, seconds] : result.timings)
      std::fprintf(stderr, "time: %-28s %8.3f s\n", stage.c_str(), seconds);
  }
}

}  // namespace

int execute_job(const JobSpec& spec, SharedWork& shared, const std::string& label_prefix, JobOutcome* outcome) {
  const auto job_start = std::chrono::steady_clock::now();
  const Options& o = spec.options;
  const std::string& command = spec.command;
  const std::string &source_path = spec.source, &target_path = spec.target, &out_path = spec.out;
  const bool quiet = spec.quiet;
  const std::optional<ks::Shard>& shard = spec.shard;
  ks::JobOptions job = spec.job;
  if (spec.threads) ks::ThreadPool::instance().set_threads(*spec.threads);

  check_output_paths(spec);

  // The source is read shape by shape as the batches need it; the target (the
  // artist's examples) at once, and prepared (welded, factored) once for all
  // the jobs that share it.
  const std::string source_mesh = o.get("source-mesh").value_or(""), target_mesh = o.get("target-mesh").value_or("");
  const std::unique_ptr<ks::ShapeSource> source = ks::open_shape_source(source_path, source_mesh);
  const ks::TargetModel& model = shared.target(target_path, target_mesh);
  const ks::SceneContext* target_scene = shared.target_scene(target_path, target_mesh);
  const ks::BlendshapeSet& target = *model.set;
  std::optional<std::vector<ks::NamePair>> explicit_pairs;
  const std::string pairs_path = o.get("pairs").value_or("");
  if (!pairs_path.empty()) explicit_pairs = ks::read_pairs(pairs_path);
  std::vector<std::string> pair_warnings;
  const auto names = ks::match_names(source->names(), target.names, explicit_pairs, pairs_path, &pair_warnings);

  // Characters of different topology: the marker-driven correspondence,
  // loaded from --correspondence when it was saved for this pair, else solved
  // (and saved there); once per batch.
  const ks::ResolvedCorrespondence* correspondence = nullptr;
  if (auto markers_path = o.get("markers"))
    correspondence = &shared.correspondence(o.get("correspondence").value_or(""), source->neutral(), source_path,
                                            target_path, *markers_path, source_mesh, target_mesh, spec.correspondence);
  const ks::Correspondence* given = correspondence ? &correspondence->correspondence : nullptr;

  std::vector<std::string> backend_notes;
  ks::KernelBackend& backend = shared.backend(spec.backend, o.get("device").value_or(""), backend_notes);

  // Retarget: --regions FILE, or none given to the job: one region, or
  // automatic regions (--regions auto, JobOptions::automatic_regions).
  std::optional<ks::Regions> regions;
  if (auto r = o.get("regions"); r && !is_region_keyword(*r))
    regions = ks::read_regions(*r, target.neutral.F, target.vertex_count());

  // Results are written as their batches finish: the GLB's binary part and
  // the journal of finished shapes go to the job's state folder beside the
  // output, the report's entries too; they become the outputs only when the
  // job completes. A shard writes its part of the shapes, stamped with the
  // run, for `keysmith merge`.
  const std::vector<std::string> outputs = ks::job_output_names(*source, names, job);
  const ks::ShapeRange part = shard ? ks::shard_range(*shard, outputs.size()) : ks::ShapeRange{0, outputs.size()};
  const ks::Fingerprint run = job_fingerprint(command, o, backend.name());
  ks::Fingerprint state_fingerprint = run;
  if (shard) state_fingerprint.add_value("--shard", *o.get("shard"));
  if (outcome) outcome->fingerprint = state_fingerprint.id();
  ks::JobState state(out_path, state_fingerprint, spec.resume);
  const DropEmptyState drop_empty_state{state};
  if (spec.resume && !state.restart_reason().empty() && !quiet)
    std::fprintf(stderr, "note: --resume: starting %s afresh: %s\n", one_line(out_path).c_str(),
                 one_line(state.restart_reason()).c_str());
  std::string normals_note;
  const ks::GlbWriter::Storage storage =
      output_storage(spec, target, outputs, part, run, state.data_path(), target_scene, normals_note);
  JobSink sink(out_path, target.neutral, storage, o.get("report"), source_path, state);
  const size_t resumed = sink.resume();
  job.first_shape = static_cast<int>(part.begin + resumed);
  job.end_shape = static_cast<int>(part.end);
  if (resumed > 0 && !quiet)
    std::fprintf(stderr, "note: --resume: %zu of %zu shapes were done; continuing\n", resumed, part.end - part.begin);
  if (sink.unchecked() > 0 && !quiet)
    std::fprintf(stderr,
                 "note: --resume: %zu more shapes on record in %s do not match their data (a torn write or a "
                 "damaged state) and are computed again\n",
                 sink.unchecked(), one_line(state.folder()).c_str());
  std::string label = label_prefix + command + " " + out_path;
  if (shard) label += " (shard " + *o.get("shard") + ")";
  Progress progress(label, part.end - part.begin, resumed, Progress::mode_for(quiet));
  sink.start(progress);

  ks::JobResult result = command == "transfer"
                             ? ks::run_transfer(*source, model, target_path, names, given, backend, job, &sink)
                             : ks::run_retarget(*source, model, target_path, names, regions ? &*regions : nullptr,
                                                given, backend, job, &sink);
  result.notes.insert(result.notes.begin(), backend_notes.begin(), backend_notes.end());
  if (!normals_note.empty()) result.notes.push_back(normals_note);
  for (const ks::SceneContext* scene : {source->scene(), target_scene})
    if (scene && !scene->note.empty()) result.notes.push_back(scene->note);
  if (correspondence) {
    result.notes.push_back(correspondence->note);
    for (const std::string& line : ks::quality_notes(correspondence->quality)) result.notes.push_back(line);
  }

  progress.finish();
  result.shape_total = static_cast<int>(part.end - part.begin);
  result.resumed = static_cast<int>(resumed);
  result.resumed_failed = sink.resumed_failed();
  result.shape_count += result.resumed;
  result.failed += result.resumed_failed;
  const int failed = result.failed_count();
  if (outcome) outcome->shapes = result.shape_count, outcome->failed = failed;
  if (result.shape_count > 0 && failed == result.shape_count) {
    // Nothing to resume either: the same inputs fail the same way, and
    // changed ones start afresh.
    state.remove();
    if (sink.unreadable() == failed)
      throw ks::InputError(source_path + ": every shape failed to read (each named above); nothing written");
    throw ks::NumericalError("every shape failed; nothing written");
  }
  result.options_json = options_json(o);
  result.inputs_json = run.to_json();
  const auto start = std::chrono::steady_clock::now();
  sink.finish(result, o.get("report"));
  result.timings.emplace_back("finish output",
                              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());

  if (!quiet) print_summary(spec, result, failed, pair_warnings);
  if (outcome) outcome->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - job_start).count();
  return failed > 0 ? static_cast<int>(ExitCode::partial) : 0;
}

}  // namespace keysmith::cli
