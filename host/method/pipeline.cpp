#include "host/method/pipeline.h"

#include <algorithm>
#include <chrono>
#include <future>
#include <mutex>
#include <cmath>
#include <set>
#include <sstream>

#include "host/method/auto_regions.h"
#include "host/core/errors.h"
#include "host/method/mirror.h"
#include "host/method/soft_borders.h"

namespace keysmith {
namespace {

using Clock = std::chrono::steady_clock;

// Mirrored examples need a target that is symmetric: when 5% of its vertices
// reflect to more than 1% of the diagonal from the surface (3 mm on a 30 cm
// head), the mirror image is not that character's other side.
constexpr double kMirrorMaxResidual = 0.01;

// A region is far from every example for a shape when the examples' best
// blend leaves more than half of the shape's motion there unexplained (the
// relative fit residual of METHOD.md §3); a shape is reported when a quarter
// of its motion lies in such regions. The paper notes the method does not
// help there; on MakeHuman -> ICT the share did not predict the gain
// (EVALUATION.md), so the note says where the blend extrapolates, no more.
constexpr double kFarFitResidual = 0.5;
constexpr double kFarMotionShare = 0.25;

// Accumulates seconds per stage in first-use order.
class StageClock {
 public:
  explicit StageClock(JobResult& result) : result_(result) {}
  template <class Fn>
  auto time(const std::string& stage, Fn&& fn) {
    const auto start = Clock::now();
    struct Add {
      StageClock& clock; const std::string& stage; Clock::time_point start;
      ~Add() { clock.add(stage, std::chrono::duration<double>(Clock::now() - start).count()); }
    } add{*this, stage, start};
    return fn();
  }
  // Host stages of one batch run on a worker thread beside the next batch's
  // kernels (HostStage), so both threads add time.
  void add(const std::string& stage, double seconds) {
    const std::lock_guard<std::mutex> lock(mutex_);
    for (auto& [name, total] : result_.timings)
      if (name == stage) { total += seconds; return; }
    result_.timings.emplace_back(stage, seconds);
  }

 private:
  JobResult& result_;
  std::mutex mutex_;
};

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

bool all_finite(const Eigen::MatrixXd& X) { return X.allFinite(); }

double max_vertex_distance(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B) {
  return A.rows() == 0 ? 0.0 : (A - B).rowwise().norm().maxCoeff();
}

// What the method needs of the source, aligned into the target's frame.
struct SourceModel {
  Eigen::MatrixXd S0;  // aligned neutral
  RestFrames rest;
};

// Plain transfer (METHOD.md §1) from one source onto one prepared target.
class TransferEngine {
 public:
  TransferEngine(const BlendshapeSet& source, const std::string& source_path, const TargetModel& target,
                 const std::string& target_path, const Correspondence* given, KernelBackend& backend,
                 StageClock& clock, JobResult& result)
      : source_(source), target_(target), backend_(backend), clock_(clock) {
    clock.time("prepare source", [&] {
      correspondence_ = given ? *given
                              : identity_correspondence(source.neutral.F, source.vertex_count(), target.set->neutral.F,
                                                        target.set->vertex_count(), source_path, target_path);
      model_.S0 = correspondence_.align(source.neutral.V);
      model_.rest = compute_rest_frames(model_.S0, source.neutral.F);
      rows_ = energy_rows(correspondence_, model_.rest, target.rest, target.weld.welded_count());
      // The correspondence speaks of file vertices; the solve of welded ones.
      const Eigen::VectorXi& rep = target.weld.representative;
      welded_source_.resize(rep.size(), 3);
      for (Eigen::Index w = 0; w < rep.size(); ++w) welded_source_.row(w) = correspondence_.vertex_source.row(rep(w));
      welded_weight_ = target.weld.to_welded_positions(correspondence_.vertex_weight);
      return 0;
    });
    if (model_.rest.degenerate_count > 0)
      result.notes.push_back(source_path + ": " + std::to_string(model_.rest.degenerate_count) +
                             " degenerate source triangles carry no gradient and were left out of the energy");
    if (given) result.notes.push_back("correspondence: " + given->kind);
    const bool same_rows = rows_.source == target.identity_rows.source && rows_.target == target.identity_rows.target;
    if (!same_rows)
      own_system_ = clock.time("factor", [&] { return std::make_unique<PoissonSystem>(target.V0, target.rest, rows_); });
  }

  const PoissonSystem& system() const { return own_system_ ? *own_system_ : *target_.identity_system; }

  struct Output {
    std::vector<Eigen::MatrixXd> X;         // welded target positions
    std::vector<double> residual;
    std::vector<Eigen::MatrixXd> carried;   // source displacement carried to the target (welded)
  };

  // The backend half of a batch: aligned shapes, their gradients and the
  // right-hand sides.
  struct Prepared {
    std::vector<Eigen::MatrixXd> aligned, Q, rhs;
  };
  Prepared kernels(const std::vector<int>& indices) {
    Prepared p;
    p.aligned.reserve(indices.size());
    for (int k : indices) p.aligned.push_back(correspondence_.align(source_.shapes[static_cast<size_t>(k)]));
    p.Q = clock_.time("source gradients", [&] { return backend_.deformation_gradients(model_.rest, p.aligned); });
    p.rhs = clock_.time("transfer rhs", [&] { return backend_.gradient_rhs(target_.rest, rows_, p.Q); });
    return p;
  }

  // The host half: back-substitution, translation anchor, residual.
  Output solve(const Prepared& p) const {
    Output out;
    clock_.time("transfer solve", [&] {
      for (size_t b = 0; b < p.rhs.size(); ++b) {
        Eigen::MatrixXd X = system().solve(p.rhs[b]);
        out.carried.push_back(carry(p.aligned[b] - model_.S0));
        anchor_translation(X, target_.V0, out.carried.back(), system().piece(), system().piece_count());
        out.residual.push_back(system().relative_residual(X, target_.rest, rows_, p.Q[b]));
        out.X.push_back(std::move(X));
      }
      return 0;
    });
    return out;
  }

  // Transfers source shapes `indices` (one batch), both halves in turn.
  Output run(const std::vector<int>& indices) { return solve(kernels(indices)); }

  // Source displacement carried to the welded target vertices.
  Eigen::MatrixXd carry(const Eigen::MatrixXd& D) const {
    Eigen::MatrixXd out = Eigen::MatrixXd::Zero(welded_source_.rows(), 3);
    for (Eigen::Index v = 0; v < welded_source_.rows(); ++v)
      for (int k = 0; k < 3; ++k)
        if (welded_weight_(v, k) != 0.0) out.row(v) += welded_weight_(v, k) * D.row(welded_source_(v, k));
    return out;
  }

 private:
  const BlendshapeSet& source_;
  const TargetModel& target_;
  KernelBackend& backend_;
  StageClock& clock_;
  SourceModel model_;
  Correspondence correspondence_;
  TrianglePairs rows_;
  Eigen::MatrixXi welded_source_;  // correspondence_.vertex_source on welded target vertices
  Eigen::MatrixXd welded_weight_;
  std::unique_ptr<PoissonSystem> own_system_;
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

template <class Fn>
void for_batches(size_t count, int batch_size, Fn&& fn) {
  const size_t step = static_cast<size_t>(std::max(1, batch_size));
  for (size_t begin = 0; begin < count; begin += step) fn(begin, std::min(count, begin + step));
}

// Marks shapes whose result is not finite as failed, keeping the rest.
void finish_shape(ShapeResult& shape, const TargetModel& target, Eigen::MatrixXd X_welded) {
  if (!all_finite(X_welded)) {
    shape.status = ShapeStatus::failed;
    shape.error = "the solve produced non-finite positions (the source shape has extreme or collapsed triangles)";
    return;
  }
  shape.X = target.weld.to_file_positions(X_welded);
}

RegionVertices region_vertices(const Regions& regions, const Eigen::MatrixXi& F) {
  std::vector<std::vector<int>> lists(static_cast<size_t>(regions.count));
  for (Eigen::Index i = 0; i < F.rows(); ++i)
    for (int c = 0; c < 3; ++c) lists[static_cast<size_t>(regions.triangle_region(i))].push_back(F(i, c));
  RegionVertices rv;
  rv.offset.push_back(0);
  for (auto& l : lists) {
    std::sort(l.begin(), l.end());
    l.erase(std::unique(l.begin(), l.end()), l.end());
    rv.vertex.insert(rv.vertex.end(), l.begin(), l.end());
    rv.offset.push_back(static_cast<int>(rv.vertex.size()));
  }
  return rv;
}

// Share of each vertex's incident triangles (#V x #F, rows summing to 1):
// turns per-triangle weights into per-vertex weights.
Eigen::SparseMatrix<double, Eigen::RowMajor> vertex_triangle_share(const Eigen::MatrixXi& F, int vertex_count) {
  std::vector<Eigen::Triplet<double>> entries;
  std::vector<int> degree(static_cast<size_t>(vertex_count), 0);
  for (Eigen::Index i = 0; i < F.rows(); ++i)
    for (int c = 0; c < 3; ++c) ++degree[static_cast<size_t>(F(i, c))];
  for (Eigen::Index i = 0; i < F.rows(); ++i)
    for (int c = 0; c < 3; ++c)
      entries.emplace_back(F(i, c), static_cast<int>(i), 1.0 / degree[static_cast<size_t>(F(i, c))]);
  Eigen::SparseMatrix<double, Eigen::RowMajor> S(vertex_count, F.rows());
  S.setFromTriplets(entries.begin(), entries.end());
  return S;
}

}  // namespace

MirrorUse parse_mirror_use(const std::string& name) {
  if (name == "off") return MirrorUse::off;
  if (name == "own") return MirrorUse::own_shape;
  if (name == "blend") return MirrorUse::blend;
  throw std::invalid_argument("--mirror must be own, blend or off, not '" + name + "'");
}

const char* to_string(MirrorUse use) {
  switch (use) {
    case MirrorUse::off: return "off";
    case MirrorUse::own_shape: return "own";
    case MirrorUse::blend: return "blend";
  }
  return "?";
}

int JobResult::failed_count() const {
  return static_cast<int>(std::count_if(shapes.begin(), shapes.end(),
                                        [](const ShapeResult& s) { return s.status == ShapeStatus::failed; }));
}

TargetModel prepare_target(const BlendshapeSet& target) {
  TargetModel t;
  t.set = &target;
  t.diagonal = bounding_box_diagonal(target.neutral.V);
  // Coincident within 1e-9 of the diagonal in every shape: float32 files
  // store seam copies bit-identically, so this only absorbs rounding.
  t.weld = weld_coincident_vertices(target.neutral.V, target.shapes, 1e-9 * t.diagonal);
  t.V0 = t.weld.to_welded_positions(target.neutral.V);
  t.rest = compute_rest_frames(t.V0, t.weld.to_welded_faces(target.neutral.F));
  t.identity_rows = identity_pairs(t.rest, t.weld.welded_count());
  t.identity_system = std::make_unique<PoissonSystem>(t.V0, t.rest, t.identity_rows);
  return t;
}

namespace {

void note_target(JobResult& result, const TargetModel& target, const std::string& target_path) {
  if (target.weld.merged_count() > 0)
    result.notes.push_back(target_path + ": welded " + std::to_string(target.weld.merged_count()) +
                           " coincident vertices for the solve (file vertex order kept)");
  if (target.rest.degenerate_count > 0)
    result.notes.push_back(target_path + ": " + std::to_string(target.rest.degenerate_count) +
                           " degenerate target triangles were left out of the energy");
  result.notes.push_back(target_path + ": " + std::to_string(target.identity_system->piece_count()) +
                         " connected piece(s), each anchored to the neutral's place");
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

}  // namespace

JobResult run_transfer(const BlendshapeSet& source, const std::string& source_path, const BlendshapeSet& target,
                       const std::string& target_path, const std::vector<NamePair>& names,
                       const Correspondence* correspondence, KernelBackend& backend, const JobOptions& options) {
  JobResult result;
  result.command = "transfer";
  result.backend = backend.name();
  StageClock clock(result);
  const Selection sel = select_shapes(source, names, options, source_path);
  const TargetModel tm = clock.time("prepare target", [&] { return prepare_target(target); });
  note_target(result, tm, target_path);
  TransferEngine engine(source, source_path, tm, target_path, correspondence, backend, clock, result);

  HostStage host;
  for_batches(sel.source_index.size(), options.batch_size, [&](size_t begin, size_t end) {
    const std::vector<int> batch(sel.source_index.begin() + static_cast<long>(begin),
                                 sel.source_index.begin() + static_cast<long>(end));
    auto prepared = std::make_shared<TransferEngine::Prepared>(engine.kernels(batch));
    host.then([&, begin, batch, prepared] {
      auto out = engine.solve(*prepared);
      for (size_t b = 0; b < batch.size(); ++b) {
        ShapeResult shape;
        shape.name = sel.output_name[begin + b];
        shape.source_name = source.names[static_cast<size_t>(batch[b])];
        shape.solve_residual = out.residual[b];
        finish_shape(shape, tm, std::move(out.X[b]));
        result.shapes.push_back(std::move(shape));
      }
    });
  });
  host.wait();
  return result;
}

JobResult run_retarget(const BlendshapeSet& source, const std::string& source_path, const BlendshapeSet& target,
                       const std::string& target_path, const std::vector<NamePair>& names, const Regions* given_regions,
                       const Correspondence* correspondence, KernelBackend& backend, const JobOptions& options) {
  JobResult result;
  result.command = "retarget";
  result.backend = backend.name();
  StageClock clock(result);
  if (given_regions && given_regions->triangle_region.size() != target.triangle_count())
    throw InputError(given_regions->source + ": " + std::to_string(given_regions->triangle_region.size()) +
                     " region labels for " + std::to_string(target.triangle_count()) + " target triangles");
  const Selection sel = select_shapes(source, names, options, source_path);
  const TargetModel tm = clock.time("prepare target", [&] { return prepare_target(target); });
  note_target(result, tm, target_path);
  TransferEngine engine(source, source_path, tm, target_path, correspondence, backend, clock, result);

  // Training examples in the target file's morph-target order (the blend
  // order of METHOD.md §4): source index, artist shape t_M (welded).
  struct Example {
    int source_index;
    int target_order;
    std::string name;
    Eigen::MatrixXd t_file;  // the artist's shape in the file's vertex order
    Eigen::MatrixXd t;       // welded
    std::string mirrored_from;  // a mirrored example: the example it reflects
  };
  std::vector<Example> examples;
  auto chosen = [&](const NamePair& p) {
    if (options.examples.empty()) return true;
    const auto& want = options.examples;
    auto listed = [&](const std::string& n) { return std::find(want.begin(), want.end(), n) != want.end(); };
    return listed(p.source) || listed(p.target_label()) || std::any_of(p.target.begin(), p.target.end(), listed);
  };
  for (const std::string& want : options.examples) {
    const bool known = std::any_of(names.begin(), names.end(), [&](const NamePair& p) {
      return p.source == want || p.target_label() == want ||
             std::find(p.target.begin(), p.target.end(), want) != p.target.end();
    });
    if (!known)
      throw InputError(target_path + ": --examples names '" + want +
                       "', which is no target shape paired with a source expression");
  }
  for (const NamePair& p : names) {
    const int k = source.find(p.source);
    if (k < 0 || !chosen(p)) continue;
    Eigen::MatrixXd t = target.neutral.V;
    int first = target.shape_count();
    for (const std::string& part : p.target) {
      const int j = target.find(part);
      first = std::min(first, j);
      t += target.shapes[static_cast<size_t>(j)] - target.neutral.V;
    }
    std::string name = p.target.size() == 1 ? p.target.front() : p.source;
    Eigen::MatrixXd t_welded = tm.weld.to_welded_positions(t);
    examples.push_back({k, first, std::move(name), std::move(t), std::move(t_welded), ""});
  }
  if (examples.empty())
    throw InputError(target_path + ": no morph target matches a source expression; name the artist's examples "
                     "like the source's, or give --pairs");
  if (options.mirror != MirrorUse::off) {
    // Mirrored examples: a one-sided example stands, reflected, for the
    // opposite-side source expression that has no example of its own.
    std::vector<std::pair<size_t, int>> wanted;  // example, opposite source expression
    auto has_example = [&](int k) {
      return std::any_of(examples.begin(), examples.end(), [&](const Example& e) { return e.source_index == k; }) ||
             std::any_of(wanted.begin(), wanted.end(), [&](const auto& w) { return w.second == k; });
    };
    for (size_t e = 0; e < examples.size(); ++e) {
      const auto opposite = opposite_side_name(source.names[static_cast<size_t>(examples[e].source_index)]);
      const int k = opposite ? source.find(*opposite) : -1;
      if (k >= 0 && !has_example(k)) wanted.emplace_back(e, k);
    }
    if (!wanted.empty()) {
      const MirrorMap mirror =
          clock.time("mirror", [&] { return find_mirror_map(target.neutral.V, target.neutral.F); });
      result.mirror_residual_mean = mirror.residual_mean;
      result.mirror_residual_p95 = mirror.residual_p95;
      std::ostringstream note;
      note << "mirror plane: normal (" << mirror.normal.x() << ", " << mirror.normal.y() << ", " << mirror.normal.z()
           << "), reflected vertices lie " << 100 * mirror.residual_mean << "% (mean), " << 100 * mirror.residual_p95
           << "% (p95) of the diagonal from the surface";
      result.notes.push_back(note.str());
      if (mirror.residual_p95 > kMirrorMaxResidual) {
        result.notes.push_back(target_path + ": not symmetric enough for mirrored examples (p95 residual above " +
                               std::to_string(100 * kMirrorMaxResidual) + "% of the diagonal); none made");
      } else {
        for (const auto& [e, k] : wanted) {
          const Example& from = examples[e];
          std::string name = output_name(source.names[static_cast<size_t>(k)], names);
          Eigen::MatrixXd t = target.neutral.V + mirror.mirror_displacement(from.t_file - target.neutral.V, target.neutral.F);
          Eigen::MatrixXd t_welded = tm.weld.to_welded_positions(t);
          // After every artist's example in the blend order.
          const int order = target.shape_count() + static_cast<int>(e);
          result.mirrored.emplace_back(from.name, name);
          result.notes.push_back("mirrored example: '" + name + "' from '" + from.name + "' (" +
                                 (options.mirror == MirrorUse::blend ? "also blended into other shapes"
                                                                     : "its own shape only") + ")");
          examples.push_back({k, order, std::move(name), std::move(t), std::move(t_welded), from.name});
        }
      }
    }
  }
  std::stable_sort(examples.begin(), examples.end(),
                   [](const Example& a, const Example& b) { return a.target_order < b.target_order; });
  const int P = static_cast<int>(examples.size());
  for (const Example& e : examples) result.example_names.push_back(e.name);

  Regions regions;
  if (given_regions) {
    regions = *given_regions;
  } else {
    // Automatic regions from where the artist's examples are (the welded
    // target keeps the file's triangle order, so labels carry over).
    AutoRegionOptions ro;
    ro.count = options.automatic_region_count;
    ro.position_weight = kCompactRegionPositionWeight;
    std::vector<Eigen::MatrixXd> fields;
    for (const Example& e : examples)
      if (e.mirrored_from.empty() || options.mirror == MirrorUse::blend) fields.push_back(e.t - tm.V0);
    regions = clock.time("regions", [&] { return automatic_regions(tm.V0, tm.rest.F, fields, ro); });
  }
  result.region_count = regions.count;
  result.notes.push_back("regions: " + regions.source + " (" + std::to_string(regions.count) + ")");

  // §2: s_M, the mappings f_M and their decomposition, once.
  std::vector<int> example_sources;
  for (const Example& e : examples) example_sources.push_back(e.source_index);
  auto s_M = engine.run(example_sources);
  std::vector<Eigen::MatrixXd> t_M, B, E;  // artist shapes, displacements s_M - T0, corrections t_M - s_M
  for (int m = 0; m < P; ++m) {
    t_M.push_back(examples[static_cast<size_t>(m)].t);
    B.push_back(s_M.X[static_cast<size_t>(m)] - tm.V0);
    E.push_back(t_M.back() - s_M.X[static_cast<size_t>(m)]);
  }
  const auto maps = clock.time("training", [&] {
    const auto S = backend.deformation_gradients(tm.rest, s_M.X);
    const auto T = backend.deformation_gradients(tm.rest, t_M);
    return backend.decompose_mappings(S, T);
  });
  for (int m = 0; m < P; ++m) {
    const auto flagged = std::count(maps.flagged[m].begin(), maps.flagged[m].end(), 1);
    if (flagged > 0)
      result.notes.push_back("example '" + examples[static_cast<size_t>(m)].name + "': " + std::to_string(flagged) +
                             " triangles have an inverted or degenerate mapping and are left uncorrected");
  }

  // §3: Gram matrices G_r = B_r^T B_r, one column per example.
  const RegionVertices rv = region_vertices(regions, tm.rest.F);
  // Triangle i blends with weights mixing.row(i) * W (hard borders: its
  // region's row), so the kernels see one weight row per triangle.
  const auto mixing = clock.time("regions", [&] {
    return region_mixing(tm.V0, tm.rest.F, regions, options.soft_border * tm.diagonal);
  });
  const auto share = vertex_triangle_share(tm.rest.F, tm.weld.welded_count());
  const Eigen::VectorXi triangle_rows = Eigen::VectorXi::LinSpaced(tm.rest.F.rows(), 0, static_cast<int>(tm.rest.F.rows()) - 1);
  if (options.soft_border > 0) {
    std::ostringstream note;
    note << "soft region borders: Gaussian of " << options.soft_border << " times the bounding-box diagonal";
    result.notes.push_back(note.str());
  }
  std::vector<Eigen::MatrixXd> gram(static_cast<size_t>(regions.count), Eigen::MatrixXd(P, P));
  {
    const auto sums = clock.time("region sums", [&] { return backend.region_sums(rv, B, B); });
    for (int r = 0; r < regions.count; ++r)
      for (int m = 0; m < P; ++m) gram[static_cast<size_t>(r)].col(m) = sums[static_cast<size_t>(m)].Btv.row(r).transpose();
  }

  // The examples a shape's blend may use: every one, or with MirrorUse::
  // own_shape the artist's only, and the Gram matrices restricted to them.
  std::vector<int> blended;
  for (int m = 0; m < P; ++m)
    if (examples[static_cast<size_t>(m)].mirrored_from.empty() || options.mirror == MirrorUse::blend)
      blended.push_back(m);
  const int Pb = static_cast<int>(blended.size());
  std::vector<Eigen::MatrixXd> blended_gram(static_cast<size_t>(regions.count), Eigen::MatrixXd(Pb, Pb));
  for (int r = 0; r < regions.count; ++r)
    for (int a = 0; a < Pb; ++a)
      for (int c = 0; c < Pb; ++c)
        blended_gram[static_cast<size_t>(r)](a, c) =
            gram[static_cast<size_t>(r)](blended[static_cast<size_t>(a)], blended[static_cast<size_t>(c)]);

  auto example_of = [&](int source_index) {
    for (int m = 0; m < P; ++m)
      if (examples[static_cast<size_t>(m)].source_index == source_index) return m;
    return -1;
  };

  // The host half of one batch: back-substitution, translation anchor,
  // residual and the shape results, run on HostStage's worker thread.
  struct FinalStage {
    std::vector<int> batch;
    size_t begin;
    std::vector<Eigen::MatrixXd> W, W_triangle, D, corrected, rhs;
    std::vector<Eigen::VectorXd> fit, motion;
  };
  auto finish_batch = [&](const FinalStage& stage) {
    clock.time("retarget solve", [&] {
      const auto& [batch, begin, W, W_triangle, D, corrected, rhs, fit, motion] = stage;
      for (size_t b = 0; b < batch.size(); ++b) {
        ShapeResult shape;
        shape.name = sel.output_name[begin + b];
        shape.source_name = source.names[static_cast<size_t>(batch[b])];
        shape.weights = W[b];
        shape.fit_residual = fit[b];
        // Far from the examples (METHOD.md §3): the regions where even the
        // best blend leaves most of this shape's motion unexplained, and the
        // share of its motion they hold.
        const double total = motion[b].sum();
        double far = 0;
        for (int r = 0; r < regions.count; ++r)
          if (fit[b](r) > kFarFitResidual && motion[b](r) > 0) {
            shape.far_regions.push_back(r);
            far += motion[b](r);
          }
        shape.far_motion_share = total > 0 ? far / total : 0.0;
        Eigen::MatrixXd X = tm.identity_system->solve(rhs[b]);
        // Translation follows the transfer's carried displacement plus the
        // examples' own corrections blended with this shape's weights, so a
        // training shape comes back with the artist's placement.
        const Eigen::MatrixXd Wv = share * W_triangle[b];
        Eigen::MatrixXd reference = D[b];
        for (int m = 0; m < P; ++m) reference += Wv.col(m).asDiagonal() * E[static_cast<size_t>(m)];
        anchor_translation(X, tm.V0, reference, tm.identity_system->piece(), tm.identity_system->piece_count());
        shape.solve_residual = tm.identity_system->relative_residual(X, tm.rest, tm.identity_rows, corrected[b]);
        const int m = example_of(batch[b]);
        if (m >= 0) {
          shape.mirrored_from = examples[static_cast<size_t>(m)].mirrored_from;
          shape.training = shape.mirrored_from.empty();
          shape.training_error = max_vertex_distance(X, t_M[static_cast<size_t>(m)]) / tm.diagonal;
        }
        finish_shape(shape, tm, std::move(X));
        // The artist's example is written as sculpted (a mirrored one as
        // reflected); the chain's own result is what training_error measured.
        if (m >= 0 && shape.status == ShapeStatus::ok) shape.X = examples[static_cast<size_t>(m)].t_file;
        result.shapes.push_back(std::move(shape));
      }
      return 0;
    });
  };

  HostStage host;
  for_batches(sel.source_index.size(), options.batch_size, [&](size_t begin, size_t end) {
    const std::vector<int> batch(sel.source_index.begin() + static_cast<long>(begin),
                                 sel.source_index.begin() + static_cast<long>(end));
    auto s_X = engine.run(batch);
    const auto J = clock.time("target gradients", [&] { return backend.deformation_gradients(tm.rest, s_X.X); });
    std::vector<Eigen::MatrixXd> D;
    for (const auto& X : s_X.X) D.push_back(X - tm.V0);
    const auto sums = clock.time("region sums", [&] { return backend.region_sums(rv, B, D); });

    std::vector<Eigen::MatrixXd> W(batch.size()), W_triangle(batch.size());
    std::vector<Eigen::VectorXd> fit(batch.size()), motion(batch.size());
    clock.time("weights", [&] {
      for (size_t b = 0; b < batch.size(); ++b) {
        W[b].setZero(regions.count, P);
        fit[b].setZero(regions.count);
        motion[b] = sums[b].vtv;
        const int m = example_of(batch[b]);
        for (int r = 0; r < regions.count; ++r) {
          const Eigen::VectorXd btv = sums[b].Btv.row(r).transpose();
          // A training expression is its own example: one-hot weights, so the
          // chain f_M(s_M) -> t_M is exercised exactly (METHOD.md §2).
          Eigen::VectorXd w = Eigen::VectorXd::Zero(P);
          if (m >= 0) {
            w(m) = 1.0;
          } else {
            const Eigen::MatrixXd& G = blended_gram[static_cast<size_t>(r)];
            Eigen::VectorXd btv_blended(Pb);
            for (int a = 0; a < Pb; ++a) btv_blended(a) = btv(blended[static_cast<size_t>(a)]);
            const Eigen::VectorXd wb =
                region_weights(G, btv_blended, options.weight_solve, kRegionWeightRidge * G.diagonal().mean());
            for (int a = 0; a < Pb; ++a) w(blended[static_cast<size_t>(a)]) = wb(a);
          }
          W[b].row(r) = w.transpose();
          fit[b](r) = fit_residual(gram[static_cast<size_t>(r)], btv, sums[b].vtv(r), w);
        }
        W_triangle[b] = mixing * W[b];
      }
      return 0;
    });
    auto corrected = clock.time("blend", [&] {
      return backend.blend_gradients(maps, triangle_rows, W_triangle, J);
    });
    auto rhs = clock.time("retarget rhs", [&] {
      return backend.gradient_rhs(tm.rest, tm.identity_rows, corrected);
    });
    // The host half of this batch runs beside the next batch's kernels.
    auto fin = std::make_shared<FinalStage>(FinalStage{batch, begin, std::move(W), std::move(W_triangle), std::move(D),
                                             std::move(corrected), std::move(rhs), std::move(fit),
                                             std::move(motion)});
    host.then([&, fin] { finish_batch(*fin); });
  });
  host.wait();
  note_far_shapes(result);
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
