#include "host/method/pipeline.h"

#include <algorithm>
#include <future>
#include <memory>
#include <set>
#include <sstream>

#include "host/core/errors.h"
#include "host/method/auto_regions.h"
#include "host/method/keyshape_solve.h"
#include "host/method/region_model.h"
#include "host/method/stage_clock.h"
#include "host/method/target_model.h"
#include "host/method/transfer.h"

namespace keysmith {
namespace {

// Overlaps the host solves of one batch with the backend kernels of the next:
// `then` waits for the previous batch's host work (keeping results in order),
// then starts this batch's on a worker thread and returns, so the caller goes
// on to the next batch's kernels. The factored system's solve is const and
// safe to call from both threads. An exception in the host work surfaces at
// the next `then` or `wait`.
class HostStage {
 public:
  template <class Fn>
  void then(Fn fn) {
    wait();
    pending_ = std::async(std::launch::async, std::move(fn));
  }
  void wait() {
    if (pending_.valid()) pending_.get();
  }
  ~HostStage() {
    if (pending_.valid()) pending_.wait();
  }

 private:
  std::future<void> pending_;
};

// One output shape per selected source expression, named after its pair.
struct Selection {
  std::vector<int> source_index;
  std::vector<std::string> output_name;
};

Selection select_shapes(const BlendshapeSet& source, const std::vector<NamePair>& names, const JobOptions& options,
                        const std::string& source_path) {
  for (const std::string& want : options.only)
    if (source.find(want) < 0)
      throw InputError(source_path + ": --only names '" + want + "', which is not a source expression");
  Selection s;
  std::set<std::string> used;
  for (int k = 0; k < source.shape_count(); ++k) {
    const std::string& name = source.names[static_cast<size_t>(k)];
    if (!options.only.empty() && std::find(options.only.begin(), options.only.end(), name) == options.only.end())
      continue;
    const std::string out = output_name(name, names);
    if (!used.insert(out).second)
      throw InputError(source_path + ": two source expressions would both be written as '" + out + "'");
    s.source_index.push_back(k);
    s.output_name.push_back(out);
  }
  return s;
}

// Calls fn(begin, end, source indices) for consecutive batches of the selection.
template <class Fn>
void for_batches(const Selection& selection, int batch_size, Fn&& fn) {
  const size_t count = selection.source_index.size(), step = static_cast<size_t>(std::max(1, batch_size));
  for (size_t begin = 0; begin < count; begin += step) {
    const size_t end = std::min(count, begin + step);
    fn(begin, std::vector<int>(selection.source_index.begin() + static_cast<long>(begin),
                               selection.source_index.begin() + static_cast<long>(end)));
  }
}

// The result positions in the file's vertex order; a shape whose solve is not
// finite is marked failed, the rest of the batch is kept.
void finish_shape(ShapeResult& shape, const TargetModel& target, const Eigen::MatrixXd& X_welded) {
  if (!X_welded.allFinite()) {
    shape.status = ShapeStatus::failed;
    shape.error = "the solve produced non-finite positions (the source shape has extreme or collapsed triangles)";
    return;
  }
  shape.X = target.weld.to_file_positions(X_welded);
}

double max_vertex_distance(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B) {
  return A.rows() == 0 ? 0.0 : (A - B).rowwise().norm().maxCoeff();
}

void append(std::vector<std::string>& notes, const std::vector<std::string>& more) {
  notes.insert(notes.end(), more.begin(), more.end());
}

// One note naming the shapes unlike every example, most affected first.
void note_far_shapes(JobResult& result) {
  std::vector<const ShapeResult*> far;
  for (const ShapeResult& s : result.shapes)
    if (s.status == ShapeStatus::ok && s.far_motion_share > kFarMotionShare) far.push_back(&s);
  if (far.empty()) return;
  std::stable_sort(far.begin(), far.end(), [](const ShapeResult* a, const ShapeResult* b) {
    return a->far_motion_share > b->far_motion_share;
  });
  std::ostringstream note;
  note << "far from every example (share of the motion in regions where the examples' best blend leaves over "
       << static_cast<int>(100 * kFarFitResidual) << "% unexplained, so the correction there is extrapolated): ";
  // The first ten on the line; every shape's share is in the report.
  const size_t listed = std::min<size_t>(far.size(), 10);
  for (size_t k = 0; k < listed; ++k)
    note << (k ? ", " : "") << far[k]->name << " " << static_cast<int>(std::lround(100 * far[k]->far_motion_share))
         << "%";
  if (far.size() > listed) note << " and " << far.size() - listed << " more (--report: far_from_examples)";
  result.notes.push_back(note.str());
}

// The regions a retarget uses: the given labels, or automatic ones from where
// the blended examples move (the welded target keeps the file's triangle
// order, so labels carry over).
Regions retarget_regions(const Regions* given, const TargetModel& target, const TrainingSet& training,
                         const JobOptions& options, StageClock& clock) {
  if (given) return *given;
  AutoRegionOptions ro;
  ro.count = options.automatic_region_count;
  std::vector<Eigen::MatrixXd> fields;
  for (int m : training.blended) fields.push_back(training.examples[static_cast<size_t>(m)].t - target.V0);
  return clock.time("regions", [&] { return automatic_regions(target.V0, target.rest.F, fields, ro); });
}

}  // namespace

int JobResult::failed_count() const {
  return static_cast<int>(std::count_if(shapes.begin(), shapes.end(),
                                        [](const ShapeResult& s) { return s.status == ShapeStatus::failed; }));
}

JobResult run_transfer(const BlendshapeSet& source, const std::string& source_path, const BlendshapeSet& target,
                       const std::string& target_path, const std::vector<NamePair>& names,
                       const Correspondence* correspondence, KernelBackend& backend, const JobOptions& options) {
  JobResult result;
  result.command = "transfer";
  result.backend = backend.name();
  StageClock clock;
  const Selection sel = select_shapes(source, names, options, source_path);
  const TargetModel tm = clock.time("prepare target", [&] { return prepare_target(target); });
  append(result.notes, target_notes(tm, target_path));
  const DeformationTransfer transfer(source, source_path, tm, target_path, correspondence, clock);
  append(result.notes, transfer.notes());

  HostStage host;
  for_batches(sel, options.batch_size, [&](size_t begin, const std::vector<int>& batch) {
    auto prepared = std::make_shared<DeformationTransfer::Prepared>(transfer.right_hand_sides(backend, batch));
    host.then([&, begin, batch, prepared] {
      const auto out = transfer.solve(*prepared);
      for (size_t b = 0; b < batch.size(); ++b) {
        ShapeResult shape;
        shape.name = sel.output_name[begin + b];
        shape.source_name = source.names[static_cast<size_t>(batch[b])];
        shape.solve_residual = out.shapes[b].residual;
        finish_shape(shape, tm, out.shapes[b].X);
        result.shapes.push_back(std::move(shape));
      }
    });
  });
  host.wait();
  result.timings = clock.timings();
  return result;
}

JobResult run_retarget(const BlendshapeSet& source, const std::string& source_path, const BlendshapeSet& target,
                       const std::string& target_path, const std::vector<NamePair>& names, const Regions* given_regions,
                       const Correspondence* correspondence, KernelBackend& backend, const JobOptions& options) {
  JobResult result;
  result.command = "retarget";
  result.backend = backend.name();
  StageClock clock;
  if (given_regions) check_region_count(*given_regions, target.triangle_count(), "target");
  const Selection sel = select_shapes(source, names, options, source_path);
  const TargetModel tm = clock.time("prepare target", [&] { return prepare_target(target); });
  append(result.notes, target_notes(tm, target_path));
  const DeformationTransfer transfer(source, source_path, tm, target_path, correspondence, clock);
  append(result.notes, transfer.notes());

  // §2: the examples (mirrored ones included) and their mappings.
  const TrainingSet training =
      select_training_set(source, target, target_path, names, tm, options.examples, options.mirror, clock);
  append(result.notes, training.notes);
  result.example_names = training.names();
  result.mirror_residual_mean = training.mirror_residual_mean;
  result.mirror_residual_p95 = training.mirror_residual_p95;
  result.mirrored = training.mirrored;
  const Regions regions = retarget_regions(given_regions, tm, training, options, clock);
  result.region_count = regions.count;
  result.notes.push_back("regions: " + regions.source + " (" + std::to_string(regions.count) + ")");
  const TrainedMappings trained = train_mappings(training, transfer, tm, backend, clock);
  append(result.notes, trained.notes);

  // §3: the region model, once.
  const RegionModel model =
      build_region_model(regions, tm, trained.B, training.blended, options.soft_border, backend, clock);
  if (options.soft_border > 0) {
    std::ostringstream note;
    note << "soft region borders: Gaussian of " << options.soft_border << " times the bounding-box diagonal";
    result.notes.push_back(note.str());
  }

  // Per batch: transfer (§1), weights (§3), blend (§4) on this thread; the
  // keyshape solves (§5) on HostStage's worker, beside the next batch.
  HostStage host;
  for_batches(sel, options.batch_size, [&](size_t begin, const std::vector<int>& batch) {
    struct Stage {
      std::vector<Eigen::MatrixXd> D, corrected, rhs;
      std::vector<ShapeWeights> weights;
    };
    auto stage = std::make_shared<Stage>();
    std::vector<Eigen::MatrixXd> s_X;
    for (Keyshape& k : transfer.run(backend, batch).shapes) s_X.push_back(std::move(k.X));
    const auto J = clock.time("target gradients", [&] { return backend.deformation_gradients(tm.rest, s_X); });
    for (const auto& X : s_X) stage->D.push_back(X - tm.V0);
    const auto sums =
        clock.time("region sums", [&] { return backend.region_sums(model.vertices, trained.B, stage->D); });
    std::vector<Eigen::MatrixXd> W_triangle;
    clock.time("weights", [&] {
      for (size_t b = 0; b < batch.size(); ++b) {
        stage->weights.push_back(
            fit_shape_weights(model, sums[b], training.example_of(batch[b]), options.weight_solve));
        W_triangle.push_back(stage->weights.back().W_triangle);
      }
      return 0;
    });
    stage->corrected = clock.time("blend", [&] { return backend.blend_gradients(trained.maps, W_triangle, J); });
    stage->rhs =
        clock.time("retarget rhs", [&] { return backend.gradient_rhs(tm.rest, tm.identity_rows, stage->corrected); });
    host.then([&, begin, batch, stage] {
      clock.time("retarget solve", [&] {
        for (size_t b = 0; b < batch.size(); ++b) {
          const ShapeWeights& w = stage->weights[b];
          ShapeResult shape;
          shape.name = sel.output_name[begin + b];
          shape.source_name = source.names[static_cast<size_t>(batch[b])];
          shape.weights = w.W;
          shape.fit_residual = w.fit;
          shape.far_regions = w.far_regions;
          shape.far_motion_share = w.far_motion_share;
          const Keyshape k =
              solve_keyshape(*tm.identity_system, tm.V0, tm.rest, tm.identity_rows, stage->rhs[b], stage->corrected[b],
                             blended_reference(stage->D[b], model.vertex_share * w.W_triangle, trained.E));
          shape.solve_residual = k.residual;
          const int m = training.example_of(batch[b]);
          if (m >= 0) {
            shape.mirrored_from = training.examples[static_cast<size_t>(m)].mirrored_from;
            shape.training = shape.mirrored_from.empty();
            shape.training_error = max_vertex_distance(k.X, training.examples[static_cast<size_t>(m)].t) / tm.diagonal;
          }
          finish_shape(shape, tm, k.X);
          // The artist's example is written as sculpted (a mirrored one as
          // reflected); the chain's own result is what training_error measured.
          if (m >= 0 && shape.status == ShapeStatus::ok) shape.X = training.examples[static_cast<size_t>(m)].t_file;
          result.shapes.push_back(std::move(shape));
        }
        return 0;
      });
    });
  });
  host.wait();
  note_far_shapes(result);
  result.timings = clock.timings();
  return result;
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
