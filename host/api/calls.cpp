// transfer, retarget, RetargetModel, CorrespondenceModel and evaluate
// (include/keysmith/retarget.h) over the method's jobs (host/method/pipeline.h).
#include <atomic>
#include <cmath>
#include <sstream>

#include "compute/backend_choice.h"
#include "compute/math/parallel_for.h"
#include "host/analysis/evaluate.h"
#include "host/analysis/report.h"
#include "host/api/job_options.h"
#include "host/api/blendshapes_data.h"
#include "host/core/errors.h"
#include "host/io/markers.h"
#include "host/io/pairs.h"
#include "host/io/regions.h"
#include "host/method/correspondence/correspondence_cache.h"
#include "host/method/pipeline.h"
#include "host/method/target_model.h"
#include "keysmith/retarget.h"

namespace keysmith {

// The marker-driven correspondence and its quality report.
struct CorrespondenceModel::Data {
  ResolvedCorrespondence resolved;
  CorrespondenceKey key;
  std::vector<std::string> notes;
};

namespace {

template <class Parse>
auto parse_choice(Parse parse, const std::string& value) {
  try {
    return parse(value);
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
}

// The method's options for these, checked first (check_options and
// method_options, job_options.h).
JobOptions job_options(const TransferOptions& o) {
  RetargetOptions as_retarget;
  static_cast<TransferOptions&>(as_retarget) = o;
  check_options(as_retarget, false, OptionNames::api);
  return method_options(as_retarget, false);
}

JobOptions job_options(const RetargetOptions& o) {
  check_options(o, true, OptionNames::api);
  return method_options(o, true);
}

// Uses `threads` for one call (0: leaves the pool as it is), then the count before.
class ThreadsForCall {
 public:
  explicit ThreadsForCall(int threads) : before_(ThreadPool::instance().threads()) {
    if (threads > 0) ThreadPool::instance().set_threads(threads), changed_ = true;
  }
  ~ThreadsForCall() {
    if (changed_) ThreadPool::instance().set_threads(before_);
  }

 private:
  long before_;
  bool changed_ = false;
};

// Keeps every result, and after each batch tells the caller how far the call
// has got and asks whether to stop.
class CollectingSink final : public ResultSink {
 public:
  CollectingSink(const TransferOptions& options, size_t total) : options_(options), total_(total) {}
  void add(ShapeResult&& shape) override {
    if (shape.status != ShapeStatus::ok) ++failed_;
    shapes.push_back(std::move(shape));
  }
  void end_batch() override {
    if (options_.progress) options_.progress(Progress{shapes.size(), failed_, total_});
    if (options_.cancelled && options_.cancelled()) throw Cancelled();
  }
  std::vector<ShapeResult> shapes;

 private:
  const TransferOptions& options_;
  size_t total_, failed_ = 0;
};

std::vector<NamePair> name_pairs(const Blendshapes& source, const Blendshapes& target, const std::string& pairs_path,
                                 std::vector<std::string>& warnings) {
  std::optional<std::vector<NamePair>> explicit_pairs;
  if (!pairs_path.empty()) explicit_pairs = read_pairs(pairs_path);
  return match_names(source.names(), target.names(), explicit_pairs, pairs_path, &warnings);
}

// The public result of a job run into `sink`, on `target`'s neutral.
Result make_result(JobResult&& job, CollectingSink& sink, const Blendshapes& target,
                   const std::vector<std::string>& warnings) {
  Result result;
  std::vector<std::string> names;
  std::vector<const Eigen::MatrixXd*> positions;
  for (const ShapeResult& s : sink.shapes) {
    ShapeOutcome o;
    o.name = s.name;
    o.source_name = s.source_name;
    o.ok = s.status == ShapeStatus::ok;
    o.error = s.error;
    o.training = s.training;
    o.mirrored_from = s.mirrored_from;
    o.overshoot = s.overshoot;
    result.outcomes.push_back(o);
    if (o.ok) names.push_back(s.name), positions.push_back(&s.X);
  }
  result.shapes = from_positions(target, names, positions);
  job.shapes = std::move(sink.shapes);
  result.report_json = report_json(job);
  result.backend = job.backend;
  result.notes = job.notes;
  result.warnings = warnings;
  result.warnings.insert(result.warnings.end(), job.warnings.begin(), job.warnings.end());
  return result;
}

const Correspondence* given_correspondence(const CorrespondenceModel* model) {
  return model ? &model->data().resolved.correspondence : nullptr;
}

}  // namespace

int Result::failed_count() const {
  int failed = 0;
  for (const ShapeOutcome& o : outcomes) failed += !o.ok;
  return failed;
}

const char* version() { return KEYSMITH_VERSION; }

CorrespondenceModel::CorrespondenceModel(std::shared_ptr<const Data> data) : data_(std::move(data)) {}

CorrespondenceModel CorrespondenceModel::solve(const Blendshapes& source, const Blendshapes& target,
                                               const std::string& markers, double keep_rest,
                                               const std::string& cache) {
  RetargetOptions checked;
  checked.keep_rest = keep_rest;
  check_options(checked, false, OptionNames::api);
  CorrespondenceOptions options;
  options.keep_rest_distance = keep_rest;
  const std::vector<Marker> pairs = read_markers(markers, source.vertex_count(), target.vertex_count());
  auto d = std::make_shared<Data>();
  d->resolved = load_or_solve_correspondence(cache, source.data().mesh, target.data().mesh, pairs, markers, options);
  d->key = correspondence_key(source.data().mesh, target.data().mesh, pairs, options);
  d->notes.push_back(d->resolved.note);
  for (const std::string& line : quality_notes(d->resolved.quality)) d->notes.push_back(line);
  return CorrespondenceModel(std::move(d));
}

const std::vector<std::string>& CorrespondenceModel::notes() const { return data_->notes; }
bool CorrespondenceModel::loaded() const { return data_->resolved.loaded; }
void CorrespondenceModel::save(const std::string& path) const {
  save_correspondence(path, data_->key, data_->resolved.correspondence, data_->resolved.quality);
}

// What a RetargetModel keeps: copies of the target (the model points into
// it), its prepared form, the correspondence, the backend and the prepared
// retarget; the source's neutral is kept by the prepared retarget.
struct RetargetModel::State {
  RetargetOptions options;
  Blendshapes target;
  BlendshapeSet target_set;
  TargetModel model;
  std::optional<CorrespondenceModel> correspondence;
  std::unique_ptr<KernelBackend> backend;
  std::vector<std::string> backend_notes, notes, warnings;
  std::vector<NamePair> names;
  std::optional<Regions> regions;
  std::unique_ptr<PreparedRetarget> prepared;
};

RetargetModel::RetargetModel(const Blendshapes& source, const Blendshapes& target, const RetargetOptions& options,
                             const CorrespondenceModel* correspondence)
    : s_(std::make_unique<State>()) {
  State& s = *s_;
  const JobOptions job = job_options(options);
  const BackendChoice choice = parse_choice(parse_backend_choice, options.backend);
  const ThreadsForCall threads(options.threads);
  s.options = options;
  s.target = target;
  s.names = name_pairs(source, target, options.pairs, s.warnings);
  if (options.regions != "one" && options.regions != "auto")
    s.regions = read_regions(options.regions, target.data().mesh.F, target.vertex_count());
  s.target_set = to_blendshape_set(target);
  s.model = prepare_target(s.target_set);
  if (correspondence)
    s.correspondence = *correspondence;
  else if (!options.markers.empty())
    s.correspondence =
        CorrespondenceModel::solve(source, target, options.markers, options.keep_rest, options.correspondence);
  s.backend = select_backend(choice, options.device, s.backend_notes);
  const std::unique_ptr<ShapeSource> src = blendshapes_source(source);
  s.prepared = std::make_unique<PreparedRetarget>(*src, s.model, target.label(), s.names,
                                                  s.regions ? &*s.regions : nullptr,
                                                  given_correspondence(s.correspondence ? &*s.correspondence : nullptr),
                                                  *s.backend, job);
  s.notes = s.backend_notes;
  const std::vector<std::string>& setup_notes = s.prepared->setup().notes;
  s.notes.insert(s.notes.end(), setup_notes.begin(), setup_notes.end());
  if (s.correspondence) s.notes.insert(s.notes.end(), s.correspondence->notes().begin(), s.correspondence->notes().end());
}

RetargetModel::~RetargetModel() = default;
RetargetModel::RetargetModel(RetargetModel&&) noexcept = default;
RetargetModel& RetargetModel::operator=(RetargetModel&&) noexcept = default;

Result RetargetModel::apply(const Blendshapes& shapes) const { return apply(shapes, s_->options); }

Result RetargetModel::apply(const Blendshapes& shapes, const TransferOptions& options) const {
  State& s = *s_;
  JobOptions job = job_options(s.options);
  const JobOptions call = job_options(options);
  job.only = call.only;
  job.batch_size = call.batch_size;
  const ThreadsForCall threads(options.threads);
  const std::unique_ptr<ShapeSource> src = blendshapes_source(shapes);
  CollectingSink sink(options, job_output_names(*src, s.names, job).size());
  JobResult run = s.prepared->run(*src, job, &sink);
  run.notes.insert(run.notes.begin(), s.backend_notes.begin(), s.backend_notes.end());
  if (s.correspondence) run.notes.insert(run.notes.end(), s.correspondence->notes().begin(), s.correspondence->notes().end());
  return make_result(std::move(run), sink, s.target, s.warnings);
}

const std::vector<std::string>& RetargetModel::example_names() const { return s_->prepared->setup().example_names; }
const std::vector<std::string>& RetargetModel::notes() const { return s_->notes; }

Result retarget(const Blendshapes& source, const Blendshapes& target, const RetargetOptions& options) {
  return RetargetModel(source, target, options).apply(source, options);
}

Result transfer(const Blendshapes& source, const Blendshapes& target, const TransferOptions& options) {
  const JobOptions job = job_options(options);
  const BackendChoice choice = parse_choice(parse_backend_choice, options.backend);
  const ThreadsForCall threads(options.threads);
  std::vector<std::string> warnings, backend_notes;
  const std::vector<NamePair> names = name_pairs(source, target, options.pairs, warnings);
  const BlendshapeSet target_set = to_blendshape_set(target);
  const TargetModel model = prepare_target(target_set);
  std::optional<CorrespondenceModel> correspondence;
  if (!options.markers.empty())
    correspondence =
        CorrespondenceModel::solve(source, target, options.markers, options.keep_rest, options.correspondence);
  const std::unique_ptr<KernelBackend> backend = select_backend(choice, options.device, backend_notes);
  const std::unique_ptr<ShapeSource> src = blendshapes_source(source);
  CollectingSink sink(options, job_output_names(*src, names, job).size());
  JobResult run = run_transfer(*src, model, target.label(), names,
                               given_correspondence(correspondence ? &*correspondence : nullptr), *backend, job, &sink);
  run.notes.insert(run.notes.begin(), backend_notes.begin(), backend_notes.end());
  if (correspondence) run.notes.insert(run.notes.end(), correspondence->notes().begin(), correspondence->notes().end());
  return make_result(std::move(run), sink, target, warnings);
}

std::string evaluate(const Blendshapes& result, const Blendshapes& reference, const EvaluationOptions& options) {
  std::optional<std::vector<NamePair>> pairs;
  if (!options.pairs.empty()) pairs = read_pairs(options.pairs);
  EvaluateOptions eo;
  eo.exclude = options.exclude;
  if (options.training) eo.exclude.insert(eo.exclude.end(), options.training->names().begin(), options.training->names().end());
  const BlendshapeSet result_set = to_blendshape_set(result), reference_set = to_blendshape_set(reference);
  const Evaluation ev = keysmith::evaluate(result_set, result.label(), reference_set, reference.label(), pairs, eo);
  std::optional<Evaluation> base;
  if (options.baseline) {
    EvaluateOptions base_options = eo;
    for (const ShapeScore& s : ev.shapes)
      if (s.contact) base_options.contacts.emplace(s.reference, s.contact->pairs);
    base = keysmith::evaluate(to_blendshape_set(*options.baseline), options.baseline->label(), reference_set,
                              reference.label(), pairs, base_options);
  }
  return evaluation_json(ev, base ? &*base : nullptr, nullptr);
}

}  // namespace keysmith
