// Running file jobs (include/keysmith/job.h): a job's options checked
// before any file is touched (job_options.h), then run with what the jobs of
// one runner share (a target read and factored once, a correspondence solved
// once, the backend set up once): plan -> open -> state -> run -> finish.
#include "host/api/job_runner.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <initializer_list>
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
#include "host/api/job_options.h"
#include "host/api/option_values.h"

namespace keysmith {

namespace ks = keysmith;

JobObserver::~JobObserver() = default;
void JobObserver::started(const std::string&, size_t, size_t) {}
void JobObserver::advanced(size_t, size_t) {}
void JobObserver::finished() {}
void JobObserver::failed() {}
void JobObserver::line(Line, const std::string&) {}

namespace {

// The observer of a caller that gave none.
JobObserver& silent() {
  static JobObserver none;
  return none;
}

// Where a job's results go: the output (a GLB, or an OBJ folder) and, with
// --report, the report, both written as results arrive, and the job's resumable state (each
// finished shape's journal line after its batch); a failed shape's error line
// goes to stderr at once.
class JobSink final : public ks::ResultSink {
 public:
  JobSink(const std::string& out_path, const ks::Mesh& neutral, const ks::GlbWriter::Storage& storage,
          const std::string& report_path, std::string source_path, ks::JobState& state, JobObserver& observer)
      : output_(ks::open_output(out_path, neutral, storage)),
        source_path_(std::move(source_path)),
        state_(state),
        observer_(observer) {
    if (!report_path.empty()) report_.emplace(report_path, state.folder() + "/report-entries");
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
        error_lines_.push_back(e.error);
      }
    }
    return kept;
  }
  int resumed_failed() const { return resumed_failed_; }
  // Shapes on record in the saved state whose data did not check out (a
  // torn last batch, or a damaged state): computed again.
  size_t unchecked() const { return unchecked_; }

  // The job has started: the resumed failures are said again.
  void start() {
    for (const std::string& line : error_lines_) observer_.line(JobObserver::Line::error, line);
    observer_.advanced(0, static_cast<size_t>(resumed_failed_));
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
      observer_.line(JobObserver::Line::error, entry.error);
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
    observer_.advanced(batch_done_, batch_failed_);
    batch_done_ = batch_failed_ = 0;
  }

  // The report first, then the output: if the output cannot be written the
  // report goes again, so that a failure leaves neither.
  void finish(const ks::JobResult& result, const std::string& report_path) {
    if (report_) report_->finish(result);
    try {
      output_->finish();
    } catch (...) {
      if (!report_path.empty()) {
        std::error_code ignored;
        std::filesystem::remove(report_path, ignored);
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
  JobObserver& observer_;
  std::vector<std::string> error_lines_;
  int resumed_failed_ = 0, unreadable_ = 0;
  size_t unchecked_ = 0;
  size_t batch_done_ = 0, batch_failed_ = 0;
};

// Refuses, before any work, outputs that could not be written or would
// overwrite an input: a missing folder, a folder where a file goes, the
// source itself, an OBJ folder output over a folder keysmith did not write. Found at the end, they would cost the whole job.
void check_output_paths(const JobRequest& spec) {
  namespace fs = std::filesystem;
  std::vector<std::pair<std::string, std::string>> outputs = {{"--out", spec.out}};
  if (!spec.report.empty()) outputs.emplace_back("--report", spec.report);
  std::vector<std::pair<std::string, std::string>> inputs = {{"--source", spec.source}, {"--target", spec.target}};
  for (const JobOption* option : job_options_of(spec.command))
    if (option->kind == OptionKind::path && option->role != OptionRole::output && option->name != "source" &&
        option->name != "target")
      if (const std::string path = option->value(spec); !path.empty() && !(option->name == "regions" && is_region_keyword(path)))
        inputs.emplace_back("--" + option->name, path);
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
  JobObserver& observer;
  ~DropEmptyState() {
    if (!state.has_entries())
      state.remove();
    else if (std::uncaught_exceptions() > 0)
      observer.line(JobObserver::Line::kept, "the shapes finished so far are kept in " + state.folder() + "/ for --resume");
  }
};

// How the output is stored: the JSON reservation (the shard's, with the whole
// run's in its stamp), the state folder's data file, normals, the shard's
// stamp and the target's context. Normals unless asked not to, or unless the
// whole run's shapes could pass the GLB's 4 GiB with them (decided on the
// counts alone, so that every shard of a run decides alike; `normals_note`
// says so then).
ks::GlbWriter::Storage output_storage(const JobRequest& spec, const std::optional<ks::Shard>& shard,
                                      const ks::BlendshapeSet& target, const std::vector<std::string>& outputs,
                                      const ks::ShapeRange& part, const ks::Fingerprint& run,
                                      const std::string& data_path, const ks::SceneContext* target_scene,
                                      std::string& normals_note) {
  ks::GlbWriter::Storage storage;
  const std::uint64_t whole_reserve = ks::GlbWriter::json_reserve_for(target.vertex_count(), outputs);
  storage.reserve_json =
      shard ? ks::GlbWriter::json_reserve_for(
                  target.vertex_count(), std::vector<std::string>(outputs.begin() + static_cast<long>(part.begin),
                                                                  outputs.begin() + static_cast<long>(part.end)))
            : whole_reserve;
  storage.data_path = data_path;
  size_t longest_name = 0;
  for (const std::string& name : outputs) longest_name = std::max(longest_name, name.size());
  const bool wanted = ks::is_glb_output(spec.out) && spec.normals;
  const bool fit =
      ks::GlbWriter::normals_fit(target.vertex_count(), target.triangle_count(), outputs.size(), longest_name);
  storage.normals = wanted && fit;
  if (wanted && !fit)
    normals_note = "no normals written: " + std::to_string(outputs.size()) + " shapes of " +
                   std::to_string(target.vertex_count()) +
                   " vertices with their normals could pass the 4 GiB a GLB holds (--shard splits a run)";
  if (shard) {
    storage.asset_extras = ks::shard_extras({run.id(), *shard, outputs.size(), whole_reserve, storage.normals});
    storage.sealed = true;  // merge checks that each part is the file written (glb_writer.h, check_seal)
  }
  if (target_scene) storage.scene = *target_scene;
  return storage;
}

// The summary, warnings, notes and (verbose) stage times, to the observer.
void tell_summary(const JobRequest& spec, const ks::JobResult& result, int failed,
                  const std::vector<std::string>& warnings, JobObserver& observer) {
  char summary[512];
  std::snprintf(summary, sizeof summary, "%s: %d shapes written to %s (%d failed) with the %s backend",
                spec.command.c_str(), result.shape_count - failed, spec.out.c_str(), failed, result.backend.c_str());
  observer.line(JobObserver::Line::summary, summary);
  for (const std::string& warning : warnings) observer.line(JobObserver::Line::warning, warning);
  for (const std::string& warning : result.warnings) observer.line(JobObserver::Line::warning, warning);
  for (const std::string& note : result.notes) observer.line(JobObserver::Line::note, note);
  if (spec.verbose) {
    char line[256];
    std::snprintf(line, sizeof line, "set-up %.3f s", result.setup_seconds);
    observer.line(JobObserver::Line::time, line);
    for (const auto& [stage, seconds] : result.timings) {
      std::snprintf(line, sizeof line, "%-28s %8.3f s", stage.c_str(), seconds);
      observer.line(JobObserver::Line::time, line);
    }
  }
}

// What the job's inputs told: the backend's notes first, then the output's
// normals, each file's scene and the correspondence with its quality.
void add_input_notes(ks::JobResult& result, const std::vector<std::string>& backend_notes,
                     const std::string& normals_note, std::initializer_list<const ks::SceneContext*> scenes,
                     const ks::ResolvedCorrespondence* correspondence) {
  result.notes.insert(result.notes.begin(), backend_notes.begin(), backend_notes.end());
  if (!normals_note.empty()) result.notes.push_back(normals_note);
  for (const ks::SceneContext* scene : scenes)
    if (scene && !scene->note.empty()) result.notes.push_back(scene->note);
  if (correspondence) {
    result.notes.push_back(correspondence->note);
    for (const std::string& line : ks::quality_notes(correspondence->quality)) result.notes.push_back(line);
  }
}

}  // namespace

std::string job_state_id(const JobRequest& request, SharedWork& shared) {
  std::vector<std::string> notes;
  const KernelBackend& backend =
      shared.backend(ks::parse_backend_choice(request.options.backend), request.options.device, notes);
  return job_fingerprint(request, backend.name(), true).id();
}

JobSummary execute_job(const JobRequest& spec, SharedWork& shared, JobObserver& observer,
                       const std::string& label_prefix) {
  const auto job_start = std::chrono::steady_clock::now();
  const RetargetOptions& o = spec.options;
  const std::string& command = spec.command;
  const std::string &source_path = spec.source, &target_path = spec.target, &out_path = spec.out;
  const bool quiet = spec.quiet;
  const std::optional<ks::Shard> shard =
      spec.shard.empty() ? std::nullopt : std::optional<ks::Shard>(ks::parse_shard(spec.shard));
  ks::JobOptions job = method_options(spec.options, command == "retarget");
  ks::CorrespondenceOptions correspondence_options;
  correspondence_options.keep_rest_distance = o.keep_rest;
  if (o.threads > 0) ks::ThreadPool::instance().set_threads(o.threads);
  JobSummary summary;

  check_output_paths(spec);

  // The source is read shape by shape as the batches need it; the target (the
  // artist's examples) at once, and prepared (welded, factored) once for all
  // the jobs that share it.
  const std::unique_ptr<ks::ShapeSource> source = ks::open_shape_source(source_path, spec.source_mesh);
  const ks::TargetModel& model = shared.target(target_path, spec.target_mesh);
  const ks::SceneContext* target_scene = shared.target_scene(target_path, spec.target_mesh);
  const ks::BlendshapeSet& target = *model.set;
  std::optional<std::vector<ks::NamePair>> explicit_pairs;
  if (!o.pairs.empty()) explicit_pairs = ks::read_pairs(o.pairs);
  std::vector<std::string> pair_warnings;
  const auto names = ks::match_names(source->names(), target.names, explicit_pairs, o.pairs, &pair_warnings);

  // Characters of different topology: the marker-driven correspondence,
  // loaded from the correspondence file when it was saved for this pair, else
  // solved (and saved there); once per batch.
  const ks::ResolvedCorrespondence* correspondence = nullptr;
  if (!o.markers.empty())
    correspondence = &shared.correspondence(o.correspondence, source->neutral(), source_path, target_path, o.markers,
                                            spec.source_mesh, spec.target_mesh, correspondence_options);
  const ks::Correspondence* given = correspondence ? &correspondence->correspondence : nullptr;

  std::vector<std::string> backend_notes;
  ks::KernelBackend& backend = shared.backend(ks::parse_backend_choice(o.backend), o.device, backend_notes);

  // Retarget: a region file, or none given to the job: one region, or
  // automatic regions (JobOptions::automatic_regions).
  std::optional<ks::Regions> regions;
  if (command == "retarget" && !is_region_keyword(o.regions))
    regions = ks::read_regions(o.regions, target.neutral.F, target.vertex_count());

  // Results are written as their batches finish: the GLB's binary part and
  // the journal of finished shapes go to the job's state folder beside the
  // output, the report's entries too; they become the outputs only when the
  // job completes. A shard writes its part of the shapes, stamped with the
  // run, for `keysmith merge`.
  const std::vector<std::string> outputs = ks::job_output_names(*source, names, job);
  const ks::ShapeRange part = shard ? ks::shard_range(*shard, outputs.size()) : ks::ShapeRange{0, outputs.size()};
  const ks::Fingerprint run = job_fingerprint(spec, backend.name(), false);
  const ks::Fingerprint state_fingerprint = job_fingerprint(spec, backend.name(), true);
  summary.fingerprint = state_fingerprint.id();
  ks::JobState state(out_path, state_fingerprint, spec.resume);
  const DropEmptyState drop_empty_state{state, observer};
  if (spec.resume && !state.restart_reason().empty() && !quiet)
    observer.line(JobObserver::Line::note,
                  "--resume: starting " + out_path + " afresh: " + state.restart_reason());
  std::string normals_note;
  const ks::GlbWriter::Storage storage =
      output_storage(spec, shard, target, outputs, part, run, state.data_path(), target_scene, normals_note);
  JobSink sink(out_path, target.neutral, storage, spec.report, source_path, state, observer);
  const size_t resumed = sink.resume();
  job.first_shape = static_cast<int>(part.begin + resumed);
  job.end_shape = static_cast<int>(part.end);
  if (resumed > 0 && !quiet)
    observer.line(JobObserver::Line::note, "--resume: " + std::to_string(resumed) + " of " +
                                               std::to_string(part.end - part.begin) + " shapes were done; continuing");
  if (sink.unchecked() > 0 && !quiet)
    observer.line(JobObserver::Line::note,
                  "--resume: " + std::to_string(sink.unchecked()) + " more shapes on record in " + state.folder() +
                      " do not match their data (a torn write or a damaged state) and are computed again");
  std::string label = label_prefix + command + " " + out_path;
  if (shard) label += " (shard " + spec.shard + ")";
  observer.started(label, part.end - part.begin, resumed);
  sink.start();

  ks::JobResult result = command == "transfer"
                             ? ks::run_transfer(*source, model, target_path, names, given, backend, job, &sink)
                             : ks::run_retarget(*source, model, target_path, names, regions ? &*regions : nullptr,
                                                given, backend, job, &sink);
  add_input_notes(result, backend_notes, normals_note, {source->scene(), target_scene}, correspondence);

  observer.finished();
  result.shape_total = static_cast<int>(part.end - part.begin);
  result.resumed = static_cast<int>(resumed);
  result.resumed_failed = sink.resumed_failed();
  result.shape_count += result.resumed;
  result.failed += result.resumed_failed;
  const int failed = result.failed_count();
  summary.shapes = result.shape_count, summary.failed = failed;
  if (result.shape_count > 0 && failed == result.shape_count) {
    // Nothing to resume either: the same inputs fail the same way, and
    // changed ones start afresh.
    state.remove();
    if (sink.unreadable() == failed)
      throw ks::InputError(source_path + ": every shape failed to read (each named above); nothing written");
    throw ks::NumericalError("every shape failed; nothing written");
  }
  result.options_json = job_options_json(spec);
  result.inputs_json = run.to_json();
  const auto start = std::chrono::steady_clock::now();
  sink.finish(result, spec.report);
  result.timings.emplace_back("finish output",
                              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());

  if (!quiet) tell_summary(spec, result, failed, pair_warnings, observer);
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - job_start).count();
  summary.exit_code = failed > 0 ? kPartialExitCode : 0;
  return summary;
}

JobRunner::JobRunner() : shared_(std::make_unique<Shared>()) {}
JobRunner::~JobRunner() = default;

JobSummary JobRunner::run(const JobRequest& request, JobObserver* observer) {
  check_job(request);
  JobObserver& o = observer ? *observer : silent();
  try {
    return execute_job(request, shared_->work, o);
  } catch (...) {
    o.failed();
    throw;
  }
}

}  // namespace keysmith
