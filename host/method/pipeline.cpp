#include "host/method/pipeline.h"

#include <algorithm>
#include <chrono>
#include <future>
#include <map>
#include <memory>
#include <set>
#include <sstream>

#include "compute/chains.h"
#include "compute/math/parallel_for.h"
#include "host/core/errors.h"
#include "host/method/auto_regions.h"
#include "host/method/keyshape_solve.h"
#include "host/method/pose_space_weights.h"
#include "host/method/region_model.h"
#include "host/method/stage_clock.h"
#include "host/method/target_model.h"
#include "host/method/transfer.h"

namespace keysmith {
namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// One output shape per selected source expression, named after its pair.
struct Selection {
  std::vector<int> source_index;
  std::vector<std::string> output_name;
};

Selection select_shapes(const ShapeSource& source, const std::vector<NamePair>& names, const JobOptions& options) {
  for (const std::string& want : options.only)
    if (source.find(want) < 0)
      throw InputError(source.path() + ": --only names '" + want + "', which is not a source expression" +
                       did_you_mean_shape(want, source.names()));
  if (source.shape_count() == 0)
    throw InputError(source.path() + ": no morph targets (expressions) to transfer: the file holds only a neutral");
  Selection s;
  std::set<std::string> used;
  for (int k = 0; k < source.shape_count(); ++k) {
    const std::string& name = source.names()[static_cast<size_t>(k)];
    if (!options.only.empty() && std::find(options.only.begin(), options.only.end(), name) == options.only.end())
      continue;
    const std::string out = output_name(name, names);
    if (!used.insert(out).second)
      throw InputError(source.path() + ": two source expressions would both be written as '" + out + "'");
    s.source_index.push_back(k);
    s.output_name.push_back(out);
  }
  return s;
}

// Calls fn(begin, source indices) for consecutive batches of the selection's
// part [options.first_shape, options.end_shape).
template <class Fn>
void for_batches(const Selection& selection, const JobOptions& options, Fn&& fn) {
  const size_t all = selection.source_index.size(), step = static_cast<size_t>(std::max(1, options.batch_size));
  const size_t count = options.end_shape < 0 ? all : std::min(all, static_cast<size_t>(options.end_shape));
  for (size_t begin = static_cast<size_t>(std::max(0, options.first_shape)); begin < count; begin += step) {
    const size_t end = std::min(count, begin + step);
    fn(begin, std::vector<int>(selection.source_index.begin() + static_cast<long>(begin),
                               selection.source_index.begin() + static_cast<long>(end)));
  }
}

// A batch of source shapes, read in parallel. A shape that cannot be read
// fails alone: its place holds the neutral (so the batch's kernels run on
// finite data) and its error is kept for its result.
struct SourceBatch {
  std::vector<Eigen::MatrixXd> shapes;
  std::vector<std::string> errors;  // empty: read fine
};

SourceBatch read_batch(const ShapeSource& source, const std::vector<int>& batch, StageClock& clock) {
  SourceBatch b;
  b.shapes.resize(batch.size());
  b.errors.resize(batch.size());
  clock.time("read", [&] {
    parallel_for(
        static_cast<long>(batch.size()),
        [&](long k) {
          try {
            b.shapes[k] = source.shape(batch[k]);
          } catch (const std::exception& e) {
            b.errors[k] = e.what();
            b.shapes[k] = source.neutral().V;
          }
        },
        1);
    return 0;
  });
  return b;
}

// Hands results to the sink (or keeps them) and counts them; remembers each
// shape's far-from-examples share for the closing note. A batch is handed
// over on a thread of its own while the next batch is computed (writing a
// GLB's data is serial work), one batch at a time, in order; an error of the
// sink surfaces at the next batch or at finish().
class Results {
 public:
  Results(JobResult& job, ResultSink* sink, StageClock& clock) : job_(job), sink_(sink), clock_(clock) {}
  ~Results() {
    if (pending_.valid()) pending_.wait();
  }

  void add_batch(std::vector<ShapeResult>&& shapes) {
    finish();
    pending_ = std::async(std::launch::async, [this, batch = std::move(shapes)]() mutable {
      clock_.time("write", [&] {
        for (ShapeResult& shape : batch) add(std::move(shape));
        if (sink_) sink_->end_batch();
        return 0;
      });
    });
  }

  // Waits for the last batch.
  void finish() {
    if (pending_.valid()) pending_.get();
  }

  // One warning naming the shapes with a vertex beyond kOvershootLimit times
  // the motion of their source and the examples, the worst first.
  void warn_overshoots() {
    finish();
    if (overshoots_.empty()) return;
    std::stable_sort(overshoots_.begin(), overshoots_.end(),
                     [](const auto& a, const auto& b) { return a.first > b.first; });
    std::ostringstream warning;
    warning << overshoots_.size() << " shape" << (overshoots_.size() == 1 ? "" : "s") << " move a vertex more than "
            << kOvershootLimit
            << " times as far as the source expression or any example moves one (likely spikes; look at them): ";
    const size_t listed = std::min<size_t>(overshoots_.size(), 10);
    warning.precision(3);
    for (size_t k = 0; k < listed; ++k)
      warning << (k ? ", " : "") << overshoots_[k].second << " " << overshoots_[k].first << "x";
    if (overshoots_.size() > listed) warning << " and " << overshoots_.size() - listed << " more (--report: overshoot)";
    job_.warnings.push_back(warning.str());
  }

  // One note naming the shapes unlike every example, most affected first.
  // With one region a shape's share is all or nothing, so the line gives
  // the names alone.
  void note_far_shapes() {
    finish();
    if (far_.empty()) return;
    std::stable_sort(far_.begin(), far_.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    const bool whole_face = job_.region_count == 1;
    std::ostringstream note;
    const std::string percent = std::to_string(static_cast<int>(100 * kFarFitResidual)) + "%";
    note << "far from every example ("
         << (whole_face ? "the examples' best blend leaves over " + percent +
                              " of the motion unexplained, so the correction is extrapolated"
                        : "share of the motion in regions where the examples' best blend leaves over " + percent +
                              " unexplained, so the correction there is extrapolated")
         << "): " << far_.size() << " of " << job_.shape_count << " shapes: ";
    // The first ten on the line; every shape's share is in the report.
    const size_t listed = std::min<size_t>(far_.size(), 10);
    for (size_t k = 0; k < listed; ++k) {
      note << (k ? ", " : "") << far_[k].second;
      if (!whole_face) note << " " << static_cast<int>(std::lround(100 * far_[k].first)) << "%";
    }
    if (far_.size() > listed) note << " and " << far_.size() - listed << " more (--report: far_from_examples)";
    job_.notes.push_back(note.str());
  }

 private:
  // On the batch's thread; the job's counters and shapes are touched by no
  // other thread until finish().
  void add(ShapeResult&& shape) {
    ++job_.shape_count;
    if (shape.status == ShapeStatus::failed) ++job_.failed;
    if (shape.status == ShapeStatus::ok && shape.far_motion_share > kFarMotionShare)
      far_.emplace_back(shape.far_motion_share, shape.name);
    if (shape.status == ShapeStatus::ok && !shape.training && shape.mirrored_from.empty() &&
        shape.overshoot > kOvershootLimit)
      overshoots_.emplace_back(shape.overshoot, shape.name);
    if (sink_)
      sink_->add(std::move(shape));
    else
      job_.shapes.push_back(std::move(shape));
  }

  JobResult& job_;
  ResultSink* sink_;
  StageClock& clock_;
  std::future<void> pending_;
  std::vector<std::pair<double, std::string>> far_, overshoots_;
};

// The result positions in the file's vertex order; a shape whose read failed
// or whose solve is not finite is marked failed, the rest of the batch is kept.
void finish_shape(ShapeResult& shape, const TargetModel& target, const Eigen::MatrixXd& D, const std::string& error) {
  if (!error.empty()) {
    shape.status = ShapeStatus::failed;
    shape.error = error;
    shape.unreadable = true;
    return;
  }
  if (!D.allFinite()) {
    shape.status = ShapeStatus::failed;
    shape.error = "the solve produced non-finite positions (the source shape has extreme or collapsed triangles)";
    return;
  }
  shape.X = target.weld.to_file_positions(target.V0 + D);
}

double largest_displacement(const Eigen::MatrixXd& D) { return D.rows() == 0 ? 0.0 : D.rowwise().norm().maxCoeff(); }

// ShapeResult::overshoot of a result displacement D against the largest
// displacement `reach` the source expression or the examples make; motions
// below 1e-4 of the diagonal count as that much, so a still source does not
// make a tiny result motion look infinite.
double overshoot(const Eigen::MatrixXd& D, double reach, double diagonal) {
  return largest_displacement(D) / std::max(reach, 1e-4 * diagonal);
}

// The largest motion any example makes: what a retargeted shape may reach
// beyond its source's own (ShapeResult::overshoot).
double largest_example_motion(const TrainingSet& training, const TargetModel& target) {
  double largest = 0;
  for (const TrainingExample& e : training.examples) largest = std::max(largest, largest_displacement(e.t - target.V0));
  return largest;
}

double max_vertex_distance(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B) {
  return A.rows() == 0 ? 0.0 : (A - B).rowwise().norm().maxCoeff();
}

void append(std::vector<std::string>& notes, const std::vector<std::string>& more) {
  notes.insert(notes.end(), more.begin(), more.end());
}

// The regions a retarget uses: the given labels, one region, or automatic ones
// from where the blended examples move (the welded target keeps the file's
// triangle order, so labels carry over).
Regions retarget_regions(const Regions* given, const TargetModel& target, const TrainingSet& training,
                         const JobOptions& options, StageClock& clock) {
  if (given) return *given;
  if (!options.automatic_regions) return single_region(static_cast<int>(target.rest.F.rows()));
  AutoRegionOptions ro;
  ro.count = options.automatic_region_count;
  std::vector<Eigen::MatrixXd> fields;
  for (int m : training.blended) fields.push_back(training.examples[static_cast<size_t>(m)].t - target.V0);
  return clock.time("regions", [&] { return automatic_regions(target.V0, target.rest.F, fields, ro); });
}

// The corrected gradient Blend_i J_i of one triangle, in double: what the
// retarget's residual report compares the solved keyshape with, with the
// chain's own triangle weights (triangle_weight_row, compute/chains.h: W the
// region weights, #regions x P, and the pose-space weights where
// `pose_space`).
tri::Mat3 corrected_gradient(const TargetModel& target, const RetargetChainData& chain, bool pose_space,
                             const Eigen::MatrixXd& W, const Eigen::MatrixXd& X, int i) {
  const Eigen::MatrixXi& F = target.rest.F;
  const tri::Mat3 J =
      tri::triangle_frame(X.row(F(i, 0)).transpose(), X.row(F(i, 1)).transpose(), X.row(F(i, 2)).transpose()) *
      tri::unpack(target.rest.Vinv.row(i));
  const MappingDecomposition& maps = *chain.maps;
  const int P = maps.examples();
  double Ji[9];
  for (int a = 0; a < 9; ++a) Ji[a] = J(a / 3, a % 3);
  std::vector<double> w(static_cast<size_t>(P), 0.0);
  triangle_weight_row(chain, W, pose_space, i, Ji, w.data());
  tri::BlendAccumulator blend;
  for (int m = 0; m < P; ++m) {
    const Eigen::MatrixXd& q = maps.quat[static_cast<size_t>(m)];
    blend.add(tri::Quat(q(i, 0), q(i, 1), q(i, 2), q(i, 3)), maps.log_sym[static_cast<size_t>(m)].row(i).transpose(),
              w[static_cast<size_t>(m)]);
  }
  return blend.mapping() * J;
}

// §3 for a batch: each shape's region weights from the host's double sums of
// its transferred displacement D[b]; a training example (examples[b] >= 0)
// takes its own one-hot weights.
std::vector<ShapeWeights> fit_batch_weights(const RegionModel& model, const std::vector<int>& examples,
                                            const std::vector<Eigen::MatrixXd>& D, WeightSolve solve) {
  std::vector<ShapeWeights> weights(examples.size());
  parallel_for(
      static_cast<long>(examples.size()),
      [&](long b) { weights[b] = fit_shape_weights(model, region_sums(model, D[b]), examples[b], solve); }, 1);
  return weights;
}

// The reported solve residual of each retargeted keyshape (displacement
// D[b]) against its corrected gradients, on `samples` sampled rows, with the
// chain's weights: chain.mixing times the region weights W[b], mixed with the
// pose-space weights where pose_space[b] is set.
void report_retarget_residuals(const TargetModel& tm, const RetargetChainData& chain,
                               const std::vector<Eigen::MatrixXd>& W, const std::vector<uint8_t>& pose_space,
                               const std::vector<Eigen::MatrixXd>& transferred, const std::vector<Eigen::MatrixXd>& D,
                               int samples, std::vector<ShapeResult>& shapes) {
  parallel_for(
      static_cast<long>(shapes.size()),
      [&](long b) {
        const Eigen::MatrixXd s_X = tm.V0 + transferred[b], X = tm.V0 + D[b];
        const bool pose = uses_pose_space(chain, pose_space, static_cast<size_t>(b));
        shapes[b].solve_residual = relative_residual(
            tm.rest, tm.identity_rows, X,
            [&](int p) { return corrected_gradient(tm, chain, pose, W[b], s_X, tm.identity_rows.target[p]); }, samples);
      },
      1);
}

// The retarget chain's inputs for a batch: each shape's region weights, and
// whether it mixes in the pose-space weights (not a training example, which
// keeps its one-hot weights: §2, it comes back exactly).
void chain_inputs(const std::vector<ShapeWeights>& weights, const std::vector<int>& examples, bool pose_space,
                  std::vector<Eigen::MatrixXd>& W, std::vector<uint8_t>& pose_of) {
  W.resize(examples.size());
  pose_of.resize(examples.size());
  for (size_t b = 0; b < examples.size(); ++b) {
    W[b] = weights[b].W;
    pose_of[b] = pose_space && examples[b] < 0;
  }
}

// A prepared retarget runs on shapes of the source it was prepared with: the
// same neutral (the transfer's rest frames and rows are that neutral's).
void check_same_neutral(const ShapeSource& shapes, const Mesh& neutral) {
  const Mesh& given = shapes.neutral();
  const bool same =
      given.V.rows() == neutral.V.rows() && given.F.rows() == neutral.F.rows() && given.F == neutral.F &&
      (given.V - neutral.V).cwiseAbs().maxCoeff() <= 1e-6 * std::max(1.0, bounding_box_diagonal(neutral.V));
  if (!same)
    throw InputError(shapes.path() + ": its neutral is not the source neutral the retarget model was built from (" +
                     std::to_string(given.V.rows()) + " vertices, " + std::to_string(given.F.rows()) +
                     " triangles; the model's has " + std::to_string(neutral.V.rows()) + " and " +
                     std::to_string(neutral.F.rows()) + ")");
}

}  // namespace

std::vector<std::string> job_output_names(const ShapeSource& source, const std::vector<NamePair>& names,
                                          const JobOptions& options) {
  return select_shapes(source, names, options).output_name;
}

JobResult run_transfer(const ShapeSource& source, const BlendshapeSet& target, const std::string& target_path,
                       const std::vector<NamePair>& names, const Correspondence* correspondence, KernelBackend& backend,
                       const JobOptions& options, ResultSink* sink) {
  const auto start = std::chrono::steady_clock::now();
  const TargetModel tm = prepare_target(target);
  const double prepare = seconds_since(start);
  JobResult result = run_transfer(source, tm, target_path, names, correspondence, backend, options, sink);
  result.timings.insert(result.timings.begin(), {"prepare target", prepare});
  result.setup_seconds += prepare;
  return result;
}

JobResult run_transfer(const ShapeSource& source, const TargetModel& tm, const std::string& target_path,
                       const std::vector<NamePair>& names, const Correspondence* correspondence, KernelBackend& backend,
                       const JobOptions& options, ResultSink* sink) {
  const auto start = std::chrono::steady_clock::now();
  JobResult result;
  result.command = "transfer";
  result.backend = backend.name();
  StageClock clock;
  Results out(result, sink, clock);
  const Selection sel = select_shapes(source, names, options);
  append(result.notes, target_notes(tm, target_path));
  DeformationTransfer transfer(source.neutral(), source.path(), tm, target_path, correspondence, backend, clock);
  append(result.notes, transfer.notes());
  result.setup_seconds = seconds_since(start);

  for_batches(sel, options, [&](size_t begin, const std::vector<int>& batch) {
    const SourceBatch read = read_batch(source, batch, clock);
    const DeformationTransfer::Batch t = transfer.transfer(read.shapes, options.residual_samples);
    std::vector<ShapeResult> shapes(batch.size());
    parallel_for(
        static_cast<long>(batch.size()),
        [&](long b) {
          ShapeResult& shape = shapes[b];
          shape.sequence = static_cast<int>(begin + b);
          shape.name = sel.output_name[begin + b];
          shape.source_name = source.names()[static_cast<size_t>(batch[b])];
          shape.solve_residual = t.residual[b];
          shape.overshoot = overshoot(t.D[b], largest_displacement(t.carried[b]), tm.diagonal);
          finish_shape(shape, tm, t.D[b], read.errors[b]);
          if (sink && shape.status == ShapeStatus::ok) sink->prepare(shape);
        },
        1);
    out.add_batch(std::move(shapes));
  });
  out.warn_overshoots();
  result.timings = clock.timings();
  return result;
}

JobResult run_retarget(const ShapeSource& source, const BlendshapeSet& target, const std::string& target_path,
                       const std::vector<NamePair>& names, const Regions* given_regions,
                       const Correspondence* correspondence, KernelBackend& backend, const JobOptions& options,
                       ResultSink* sink) {
  if (given_regions) check_region_count(*given_regions, target.triangle_count(), "target");
  const auto start = std::chrono::steady_clock::now();
  const TargetModel tm = prepare_target(target);
  const double prepare = seconds_since(start);
  JobResult result =
      run_retarget(source, tm, target_path, names, given_regions, correspondence, backend, options, sink);
  result.timings.insert(result.timings.begin(), {"prepare target", prepare});
  result.setup_seconds += prepare;
  return result;
}

// What a prepared retarget keeps between runs: everything run_retarget
// computed before its first batch.
struct PreparedRetarget::State {
  State(const ShapeSource& source, const TargetModel& target, const std::string& target_path,
        const std::vector<NamePair>& name_pairs, const Correspondence* correspondence, KernelBackend& kernel_backend,
        const JobOptions& job_options)
      : tm(target),
        backend(kernel_backend),
        options(job_options),
        names(name_pairs),
        source_neutral(source.neutral()),
        source_names(source.names()),
        transfer(source.neutral(), source.path(), tm, target_path, correspondence, backend, clock) {}

  const TargetModel& tm;
  KernelBackend& backend;
  const JobOptions options;
  const std::vector<NamePair> names;
  const Mesh source_neutral;
  const std::vector<std::string> source_names;  // the training set's source_index names these
  StageClock clock;
  DeformationTransfer transfer;
  TrainingSet training;
  TrainedMappings trained;
  std::optional<RegionModel> model;
  PoseSpaceModel pose;
  RetargetChainData chain_data;
  std::unique_ptr<RetargetChain> chain;  // null without mappings (Correction::amplitude)
  AmplitudeModel amplitude;
  double examples_reach = 0;
  JobResult setup;  // notes, examples, mirror map, regions, set-up time
};

namespace {

// §4-§5's chain, with the pose-space model when the share is above 0 (the
// chain mixes its weights into each triangle's, where it forms the
// triangle's gradient anyway).
void build_mapping_chain(PreparedRetarget::State& s) {
  const bool pose_space = s.options.pose_space_share > 0;
  if (pose_space) s.pose = s.clock.time("pose space", [&] { return build_pose_space_model(s.tm.rest, s.trained.s); });
  s.chain_data = RetargetChainData{&s.tm.rest, &s.tm.V0, &s.tm.identity_rows, &s.trained.maps, &s.model->mixing};
  if (pose_space) s.chain_data.pose = &s.pose, s.chain_data.pose_share = s.options.pose_space_share;
  s.chain = s.clock.time("chain set-up", [&] { return s.backend.retarget_chain(s.chain_data); });
}

// §4-§5 for a batch whose transfer is `t`: the chain's blend and right-hand
// sides, the solves with the anchor's blended reference, and each result's
// reported residual (into `shapes`). The retarget's displacements.
std::vector<Eigen::MatrixXd> solve_mappings(PreparedRetarget::State& s, const std::vector<ShapeWeights>& weights,
                                            const std::vector<int>& examples, const DeformationTransfer::Batch& t,
                                            const JobOptions& options, std::vector<ShapeResult>& shapes) {
  const size_t count = examples.size();
  std::vector<Eigen::MatrixXd> W;
  std::vector<uint8_t> pose_of;
  chain_inputs(weights, examples, s.options.pose_space_share > 0, W, pose_of);
  std::vector<Eigen::MatrixXd> D, Wv;
  s.clock.time("retarget rhs", [&] {
    s.chain->rhs(t.D, W, pose_of, D, Wv);
    return 0;
  });
  std::vector<Eigen::MatrixXd> references(count);
  parallel_for(
      static_cast<long>(count), [&](long b) { references[b] = blended_reference(t.D[b], Wv[b], s.trained.E); }, 1);
  s.clock.time("retarget solve", [&] {
    solve_keyshapes(*s.tm.identity_system, D, references);
    return 0;
  });
  s.clock.time("residuals", [&] {
    report_retarget_residuals(s.tm, s.chain_data, W, pose_of, t.D, D, options.residual_samples / 4, shapes);
    return 0;
  });
  return D;
}

// The amplitude model from the artist's own examples: a mirrored one is a
// reflection of one of them (on the validation halves, with them or
// without, 0.950 against 0.951 of plain transfer where the reference moves).
AmplitudeModel learn_amplitude(const TrainingSet& training, const TrainedMappings& trained, const TargetModel& tm) {
  std::vector<Eigen::MatrixXd> transferred, artist;
  for (int m = 0; m < training.size(); ++m) {
    const TrainingExample& e = training.examples[static_cast<size_t>(m)];
    if (e.mirrored()) continue;
    transferred.push_back(trained.B[static_cast<size_t>(m)]);
    artist.push_back(e.t - tm.V0);
  }
  return build_amplitude_model(tm.V0, tm.rest.F, tm.diagonal, transferred, artist);
}

}  // namespace

PreparedRetarget::PreparedRetarget(const ShapeSource& source, const TargetModel& tm, const std::string& target_path,
                                   const std::vector<NamePair>& names, const Regions* given_regions,
                                   const Correspondence* correspondence, KernelBackend& backend,
                                   const JobOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const BlendshapeSet& target = *tm.set;
  if (given_regions) check_region_count(*given_regions, target.triangle_count(), "target");
  // The selection is checked first, as a job checks its --only names before any work.
  (void)select_shapes(source, names, options);
  std::vector<std::string> target_facts = target_notes(tm, target_path);
  s_ = std::make_unique<State>(source, tm, target_path, names, correspondence, backend, options);
  State& s = *s_;
  JobResult& result = s.setup;
  result.command = "retarget";
  result.backend = backend.name();
  StageClock& clock = s.clock;
  append(result.notes, target_facts);
  append(result.notes, s.transfer.notes());

  // §2: the examples (mirrored ones included) and their mappings.
  s.training = clock.time("training set", [&] {
    return select_training_set(source, target, target_path, names, tm, options.examples, options.mirror, clock);
  });
  const TrainingSet& training = s.training;
  append(result.notes, training.notes);
  result.example_names = training.names();
  result.mirror_residual_mean = training.mirror_residual_mean;
  result.mirror_residual_p95 = training.mirror_residual_p95;
  result.mirrored = training.mirrored;
  const Regions regions = retarget_regions(given_regions, tm, training, options, clock);
  result.region_count = regions.count;
  result.notes.push_back("regions: " + regions.source + " (" + std::to_string(regions.count) + ")");
  s.trained = train_mappings(training, source, s.transfer, tm, backend, clock, uses_mapping(options.correction));
  append(result.notes, s.trained.notes);

  // §3: the region model, once; §4-§5 on the backend's chain.
  s.model.emplace(clock.time("region model", [&] {
    return build_region_model(regions, tm, s.trained.B, training.blended, options.soft_border,
                              options.mirror == MirrorUse::blend, clock);
  }));
  if (options.soft_border > 0 && regions.count > 1) {
    std::ostringstream note;
    note << "soft region borders: Gaussian of " << options.soft_border << " times the bounding-box diagonal";
    result.notes.push_back(note.str());
  }
  result.notes.push_back(std::string("correction: ") + to_string(options.correction));
  if (uses_mapping(options.correction)) build_mapping_chain(s);
  if (uses_amplitude(options.correction)) {
    s.amplitude = clock.time("amplitude", [&] { return learn_amplitude(training, s.trained, tm); });
    std::ostringstream note;
    note.precision(3);
    note << "amplitude: the examples move the target " << s.amplitude.global
         << " times as far as plain transfer (least squares over every vertex); per vertex "
         << s.amplitude.alpha.minCoeff() << " to " << s.amplitude.alpha.maxCoeff();
    result.notes.push_back(note.str());
  }
  result.setup_seconds = seconds_since(start);
  s.examples_reach = largest_example_motion(training, tm);
}

PreparedRetarget::~PreparedRetarget() = default;

const JobResult& PreparedRetarget::setup() const { return s_->setup; }

JobResult PreparedRetarget::run(const ShapeSource& source, const JobOptions& options, ResultSink* sink) {
  State& s = *s_;
  const TargetModel& tm = s.tm;
  const TrainingSet& training = s.training;
  const RegionModel& model = *s.model;
  StageClock& clock = s.clock;
  check_same_neutral(source, s.source_neutral);
  JobResult result = s.setup;
  const Selection sel = select_shapes(source, s.names, options);
  // Each selected shape's example (by source name: a source expression of
  // the training set comes back as the artist's shape), or -1.
  std::map<std::string, int> example_by_name;
  for (int m = 0; m < training.size(); ++m) {
    const TrainingExample& e = training.examples[static_cast<size_t>(m)];
    example_by_name.emplace(s.source_names.at(static_cast<size_t>(e.source_index)), m);
  }
  std::vector<int> example_of(static_cast<size_t>(source.shape_count()), -1);
  for (int k = 0; k < source.shape_count(); ++k)
    if (auto it = example_by_name.find(source.names()[static_cast<size_t>(k)]); it != example_by_name.end())
      example_of[static_cast<size_t>(k)] = it->second;
  Results out(result, sink, clock);

  for_batches(sel, options, [&](size_t begin, const std::vector<int>& batch) {
    const size_t count = batch.size();
    const SourceBatch read = read_batch(source, batch, clock);
    // §1: s_X, as displacements from the target's rest (its residual is
    // reported only when no mapping solve follows).
    const bool mapping = uses_mapping(s.options.correction);
    const DeformationTransfer::Batch t = s.transfer.transfer(read.shapes, mapping ? -1 : options.residual_samples);
    std::vector<int> examples(count);
    for (size_t b = 0; b < count; ++b) examples[b] = example_of[static_cast<size_t>(batch[b])];
    // §3: the weights of every region, from the host's double sums (with
    // the amplitude alone, for the report: how far the shape is from every
    // example).
    const std::vector<ShapeWeights> weights =
        clock.time("weights", [&] { return fit_batch_weights(model, examples, t.D, s.options.weight_solve); });
    std::vector<ShapeResult> shapes(count);
    std::vector<Eigen::MatrixXd> D = mapping ? solve_mappings(s, weights, examples, t, options, shapes) : t.D;
    if (!mapping)
      for (size_t b = 0; b < count; ++b) shapes[b].solve_residual = t.residual[b];
    if (uses_amplitude(s.options.correction))
      clock.time("amplitude", [&] {
        parallel_for(
            static_cast<long>(count),
            [&](long b) {
              if (examples[b] < 0) apply_amplitude(s.amplitude, D[b]);
            },
            1);
        return 0;
      });
    parallel_for(
        static_cast<long>(count),
        [&](long b) {
          const ShapeWeights& w = weights[b];
          ShapeResult& shape = shapes[b];
          shape.sequence = static_cast<int>(begin + b);
          shape.name = sel.output_name[begin + b];
          shape.source_name = source.names()[static_cast<size_t>(batch[b])];
          shape.weights = w.W;
          shape.fit_residual = w.fit;
          shape.far_regions = w.far_regions;
          shape.far_motion_share = w.far_motion_share;
          shape.overshoot =
              overshoot(D[b], std::max(largest_displacement(t.carried[b]), s.examples_reach), tm.diagonal);
          const int m = examples[b];
          if (m >= 0) {
            const TrainingExample& e = training.examples[static_cast<size_t>(m)];
            shape.mirrored_from = e.mirrored_from;
            shape.training = shape.mirrored_from.empty();
            if (mapping) shape.training_error = max_vertex_distance(tm.V0 + D[b], e.t) / tm.diagonal;
          }
          finish_shape(shape, tm, D[b], read.errors[b]);
          // The artist's example is written as sculpted (a mirrored one as
          // reflected); the chain's own result is what training_error measured.
          if (m >= 0 && shape.status == ShapeStatus::ok) shape.X = training.examples[static_cast<size_t>(m)].t_file;
          if (sink && shape.status == ShapeStatus::ok) sink->prepare(shape);
        },
        1);
    out.add_batch(std::move(shapes));
  });
  out.note_far_shapes();
  out.warn_overshoots();
  result.timings = clock.timings();
  return result;
}

JobResult run_retarget(const ShapeSource& source, const TargetModel& tm, const std::string& target_path,
                       const std::vector<NamePair>& names, const Regions* given_regions,
                       const Correspondence* correspondence, KernelBackend& backend, const JobOptions& options,
                       ResultSink* sink) {
  PreparedRetarget prepared(source, tm, target_path, names, given_regions, correspondence, backend, options);
  return prepared.run(source, options, sink);
}

JobResult run_transfer(const BlendshapeSet& source, const std::string& source_path, const BlendshapeSet& target,
                       const std::string& target_path, const std::vector<NamePair>& names,
                       const Correspondence* correspondence, KernelBackend& backend, const JobOptions& options) {
  return run_transfer(*memory_shape_source(source, source_path), target, target_path, names, correspondence, backend,
                      options);
}

JobResult run_retarget(const BlendshapeSet& source, const std::string& source_path, const BlendshapeSet& target,
                       const std::string& target_path, const std::vector<NamePair>& names, const Regions* regions,
                       const Correspondence* correspondence, KernelBackend& backend, const JobOptions& options) {
  return run_retarget(*memory_shape_source(source, source_path), target, target_path, names, regions, correspondence,
                      backend, options);
}

BlendshapeSet result_set(const BlendshapeSet& target, const JobResult& result) {
  BlendshapeSet out;
  out.neutral = target.neutral;
  for (const ShapeResult& s : result.shapes) {
    if (s.status != ShapeStatus::ok) continue;
    out.names.push_back(s.name);
    out.shapes.push_back(s.X);
  }
  return out;
}

}  // namespace keysmith
