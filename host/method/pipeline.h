// The two jobs, as batch loops over the method's stages (docs/method.md):
// plain deformation transfer (§1, transfer.h) and the retarget with a
// character's style: the training set (§2, training_set.h), the region model
// (§3, region_model.h), the blend (§4, the backend's blend_gradients) and the
// keyshape solve (§5, keyshape_solve.h).
//
// Data flow: BlendshapeSet -> TargetModel and DeformationTransfer (weld, rest
// frames, factored systems, once) -> batches of shapes through the backend's
// kernels -> host solves (a batch's solves overlap the next batch's kernels)
// -> results in the target file's vertex order.
#pragma once

#include "keysmith/options.h"

#include <Eigen/Core>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "compute/kernels.h"
#include "host/core/mesh.h"
#include "host/io/pairs.h"
#include "host/io/regions.h"
#include "host/io/shape_source.h"
#include "host/method/amplitude.h"
#include "host/method/auto_regions.h"
#include "host/method/correspondence/correspondence.h"
#include "host/method/pose_space_weights.h"
#include "host/method/region_weights.h"
#include "host/method/target_model.h"
#include "host/method/training_set.h"

namespace keysmith {

struct JobOptions {
  // Shapes per batch through the kernels: bounds memory (a batch holds about
  // 150 bytes per triangle per shape) while giving the kernels enough work.
  int batch_size = defaults::batch;
  // What the retarget learns from the examples (amplitude.h): the per-vertex
  // amplitude on plain transfer (the default), the paper's per-triangle
  // mappings (every option below but `examples` and `mirror` is theirs), or
  // both. Chosen by the rule of EVALUATION.md on the validation halves.
  Correction correction = Correction::amplitude;
  WeightSolve weight_solve = WeightSolve::bounded;
  // Soft region borders (automatic or given regions): each triangle blends
  // the weights of nearby regions with a Gaussian of this standard deviation,
  // as a fraction of the target's bounding-box diagonal; 0 keeps hard borders.
  // The width and the automatic region count below were chosen on MakeHuman ->
  // ICT's validation half for automatic regions (EVALUATION.md).
  double soft_border = defaults::soft_border;
  // Pose-space weights (pose_space_weights.h): each triangle's blend weights
  // are this share of how closely its transferred gradient resembles each
  // example's, and the rest its region weights; 0 keeps the region weights
  // alone (the paper's blend). Chosen on the validation halves (EVALUATION.md).
  double pose_space_share = kPoseSpaceShare;
  // Regions when none are given: one region over the whole target, or, with
  // automatic_regions, automatic_region_count regions over the triangles'
  // positions, from the training examples (auto_regions.h). One region is the
  // default: on the validation halves, where the artist's shapes move, no
  // count of automatic regions came closer to them, and every count moved the
  // still part of the face more (EVALUATION.md, "How the defaults were
  // chosen").
  bool automatic_regions = false;
  int automatic_region_count = kRetargetRegionCount;
  // Source expressions to produce (source names); empty: all.
  std::vector<std::string> only;
  // Retarget: the target shapes that are training examples (target or source
  // names); empty: every target shape that pairs with a source expression.
  std::vector<std::string> examples;
  // Retarget: a one-sided example (eyeBlinkLeft) also becomes, through the
  // target's mirror map, the example of the opposite-side source expression
  // (eyeBlinkRight) when that one has no example of its own.
  MirrorUse mirror = MirrorUse::own_shape;
  // The relative residual each result reports is measured on about this many
  // energy rows of a transfer, a quarter as many of a retarget (whose rows
  // need the blend in double); a fixed stride, so the same every run; 0:
  // every row. It is a report: the solve's accuracy does not depend on it.
  int residual_samples = 512;
  // The part of the selection to compute: its shapes [first_shape,
  // end_shape) (-1: to the end), for a shard or a resumed run. Results keep
  // their place in the whole selection (ShapeResult::sequence), and a shape's
  // result does not depend on which part is computed.
  int first_shape = 0;
  int end_shape = -1;
};

enum class ShapeStatus { ok, failed };

// ShapeResult::overshoot beyond which a job warns. The shared pairs reach
// 1.9 at most (MakeHuman -> Godette's browOuterUp: a cartoon's brows travel
// farther than a human's) and 1.1 in retarget; a mouth interior sent through
// the cheek reaches several times its source's motion.
inline constexpr double kOvershootLimit = 3.0;

struct ShapeResult {
  int sequence = 0;  // position among the job's results
  std::string name;  // output name: the target's where a pair exists, else the source's
  std::string source_name;
  ShapeStatus status = ShapeStatus::ok;
  std::string error;             // why it failed
  bool unreadable = false;       // failed because its input could not be read (bad input, not a failed solve)
  bool training = false;         // an artist-made example (output is the artist's shape)
  std::string mirrored_from;     // non-empty: a mirrored example, made from this example (output is the mirror image)
  Eigen::MatrixXd X;             // #V(target file) x 3 result positions
  double solve_residual = 0;     // relative residual of the final Poisson solve
  Eigen::MatrixXd weights;       // #regions x P blend weights (retarget only)
  Eigen::VectorXd fit_residual;  // #regions relative residual of the weight fit (retarget only)
  // Retarget: regions where the fit residual exceeds one half (the shape is
  // unlike every example there), and the share of the shape's motion (squared
  // displacement) they hold.
  std::vector<int> far_regions;
  double far_motion_share = 0;
  // Spikes: the result's largest vertex displacement over the largest the
  // source expression makes (carried into the target's frame) or, for
  // retarget, any example makes. Beyond kOvershootLimit the job warns: a
  // solve that sends a vertex that far has copied a far, unlike source
  // triangle (a mouth interior through the cheek) or extrapolated a blend.
  double overshoot = 0;
  // Training shapes: max distance between the chain's result (f_M applied to
  // s_M, solved) and the artist's shape, in units of the target's bounding-box
  // diagonal. It checks the chain; the artist's own shape is what is written.
  // NaN where no chain ran (Correction::amplitude).
  double training_error = std::numeric_limits<double>::quiet_NaN();
  // What the sink made of this result in ResultSink::prepare, if anything.
  std::shared_ptr<void> prepared;
};

// Receives each shape's result when its batch is done, in the order of the
// source's expressions (the file writers of the `keysmith` command, a
// collector in tests). A job holds no more than one batch of results.
class ResultSink {
 public:
  virtual ~ResultSink() = default;
  // Called for each result on the job's worker threads, in no particular
  // order, before add(): what the sink can do with one result alone (encoding
  // it for its file) belongs here, so that it runs in parallel; keep it in
  // `shape.prepared`. Must be safe to call from several threads at once.
  virtual void prepare(ShapeResult& shape) const { (void)shape; }
  virtual void add(ShapeResult&& shape) = 0;
  // After the last add() of each batch (on the same thread).
  virtual void end_batch() {}
};

// The output names of the shapes a job with these options produces, in
// order (the selection that first_shape and end_shape index). Throws the
// InputError the job would throw for --only names that are not there or two
// shapes that would get one name.
std::vector<std::string> job_output_names(const ShapeSource& source, const std::vector<NamePair>& names,
                                          const JobOptions& options);

struct JobResult {
  std::string command;  // "transfer" or "retarget"
  std::string backend;
  // Every result, when the job ran without a sink; empty with one.
  std::vector<ShapeResult> shapes;
  int shape_count = 0;  // results produced (with or without a sink)
  int failed = 0;       // of which failed
  // Filled in by callers that run part of a selection (a shard, a resumed
  // run): the shapes the whole part holds, and how many of shape_count (and
  // of failed) an earlier, interrupted run had done. -1: not given.
  int shape_total = -1;
  int resumed = 0, resumed_failed = 0;
  // Examples in blend order (output names; the columns of the weights): the
  // artist's, then the mirrored ones.
  std::vector<std::string> example_names;
  std::vector<std::pair<std::string, double>> timings;  // stage -> seconds
  double setup_seconds = 0;                             // from the start of the job to its first batch
  std::vector<std::string> notes;                       // facts a user should know (one line each)
  std::vector<std::string> warnings;                    // results a user should look at (one line each)
  // How the job was asked for, for its report (set by the caller; "" for
  // none): a JSON object of the options as given, and one of what the
  // result depends on (each input file's size and hash, each option that
  // changes the result: host/batch/fingerprint.h).
  std::string options_json, inputs_json;
  // Retarget with mirrored examples: the mirror map's residual (fractions of
  // the diagonal; NaN when no mirror map was needed) and each mirrored pair.
  double mirror_residual_mean = std::numeric_limits<double>::quiet_NaN();
  double mirror_residual_p95 = std::numeric_limits<double>::quiet_NaN();
  std::vector<std::pair<std::string, std::string>> mirrored;  // example -> mirrored example (output names)
  int region_count = 1;
  int failed_count() const { return failed; }
};

// Plain deformation transfer of the source's expressions onto the target
// neutral. `correspondence` null: the identity (same topology required).
// Results go to `sink`, or into JobResult::shapes without one.
JobResult run_transfer(const ShapeSource& source, const BlendshapeSet& target, const std::string& target_path,
                       const std::vector<NamePair>& names, const Correspondence* correspondence, KernelBackend& backend,
                       const JobOptions& options, ResultSink* sink = nullptr);

// The full method: the target's own shapes matched in `names` are the training
// examples. `regions` null: one region, or automatic regions with
// options.automatic_regions.
JobResult run_retarget(const ShapeSource& source, const BlendshapeSet& target, const std::string& target_path,
                       const std::vector<NamePair>& names, const Regions* regions, const Correspondence* correspondence,
                       KernelBackend& backend, const JobOptions& options, ResultSink* sink = nullptr);

// The same on a target prepared already (prepare_target), so that jobs onto
// one target share its weld, rest frames and factored system.
JobResult run_transfer(const ShapeSource& source, const TargetModel& target, const std::string& target_path,
                       const std::vector<NamePair>& names, const Correspondence* correspondence, KernelBackend& backend,
                       const JobOptions& options, ResultSink* sink = nullptr);
JobResult run_retarget(const ShapeSource& source, const TargetModel& target, const std::string& target_path,
                       const std::vector<NamePair>& names, const Regions* regions, const Correspondence* correspondence,
                       KernelBackend& backend, const JobOptions& options, ResultSink* sink = nullptr);

// A retarget prepared once and run on any number of shape sets: everything
// run_retarget computes before its first batch (the deformation transfer,
// the training set and its mappings, the regions, the region and pose-space
// models, the backend's chain) is built by the constructor from `source`
// (whose expressions the examples pair with); run() then computes the
// selected shapes of any source on the same neutral. A shape named as an
// example's source expression comes back as the artist's shape, as in the
// job. `target`, `backend` and `correspondence` must outlive it; `source`
// need not.
class PreparedRetarget {
 public:
  PreparedRetarget(const ShapeSource& source, const TargetModel& target, const std::string& target_path,
                   const std::vector<NamePair>& names, const Regions* regions, const Correspondence* correspondence,
                   KernelBackend& backend, const JobOptions& options);
  ~PreparedRetarget();
  PreparedRetarget(const PreparedRetarget&) = delete;
  PreparedRetarget& operator=(const PreparedRetarget&) = delete;

  // The shapes of `shapes` that `options` selects (only, first_shape,
  // end_shape; its batch size and residual samples), to `sink` or into the
  // result. The model's options (examples, correction, regions, weights,
  // mirror, pose space) are the constructor's. InputError when `shapes` has another
  // neutral. Not to be called from two threads at once.
  JobResult run(const ShapeSource& shapes, const JobOptions& options, ResultSink* sink = nullptr);
  // What the set-up found: notes, examples, the mirror map, the region count.
  const JobResult& setup() const;

  struct State;  // what the set-up built (pipeline.cpp)

 private:
  std::unique_ptr<State> s_;
};

// The same for a source held in memory (`source_path` names it in messages).
JobResult run_transfer(const BlendshapeSet& source, const std::string& source_path, const BlendshapeSet& target,
                       const std::string& target_path, const std::vector<NamePair>& names,
                       const Correspondence* correspondence, KernelBackend& backend, const JobOptions& options);
JobResult run_retarget(const BlendshapeSet& source, const std::string& source_path, const BlendshapeSet& target,
                       const std::string& target_path, const std::vector<NamePair>& names, const Regions* regions,
                       const Correspondence* correspondence, KernelBackend& backend, const JobOptions& options);

// The output set of a job run without a sink: the target neutral plus one
// shape per successful result.
BlendshapeSet result_set(const BlendshapeSet& target, const JobResult& result);

}  // namespace keysmith
