#include "host/method/training_set.h"

#include <algorithm>
#include <numeric>
#include <sstream>

#include "host/core/errors.h"
#include "host/method/mirror.h"

namespace keysmith {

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

int TrainingSet::example_of(int source_index) const {
  for (int m = 0; m < size(); ++m)
    if (examples[static_cast<size_t>(m)].source_index == source_index) return m;
  return -1;
}

std::vector<std::string> TrainingSet::names() const {
  std::vector<std::string> out;
  for (const TrainingExample& e : examples) out.push_back(e.name);
  return out;
}

namespace {

bool names_pair(const NamePair& p, const std::string& name) {
  return p.source == name || p.target_label() == name ||
         std::find(p.target.begin(), p.target.end(), name) != p.target.end();
}

// One-sided examples reflected into the opposite expression's example, for
// each opposite-side source expression that has none; appended to `examples`
// with blend orders after every artist's example.
void add_mirrored_examples(std::vector<TrainingExample>& examples, std::vector<int>& order, TrainingSet& set,
                           const ShapeSource& source, const BlendshapeSet& target, const std::string& target_path,
                           const std::vector<NamePair>& names, const TargetModel& model, MirrorUse mirror,
                           StageClock& clock) {
  std::vector<std::pair<size_t, int>> wanted;  // example, opposite source expression
  auto has_example = [&](int k) {
    return std::any_of(examples.begin(), examples.end(),
                       [&](const TrainingExample& e) { return e.source_index == k; }) ||
           std::any_of(wanted.begin(), wanted.end(), [&](const auto& w) { return w.second == k; });
  };
  for (size_t e = 0; e < examples.size(); ++e) {
    const auto opposite = opposite_side_name(source.names()[static_cast<size_t>(examples[e].source_index)]);
    const int k = opposite ? source.find(*opposite) : -1;
    if (k >= 0 && !has_example(k)) wanted.emplace_back(e, k);
  }
  if (wanted.empty()) return;
  const MirrorMap map = clock.time("mirror", [&] { return find_mirror_map(target.neutral.V, target.neutral.F); });
  set.mirror_residual_mean = map.residual_mean;
  set.mirror_residual_p95 = map.residual_p95;
  std::ostringstream note;
  note << "mirror plane: normal (" << map.normal.x() << ", " << map.normal.y() << ", " << map.normal.z()
       << "), reflected vertices lie " << 100 * map.residual_mean << "% (mean), " << 100 * map.residual_p95
       << "% (p95) of the diagonal from the surface";
  set.notes.push_back(note.str());
  if (map.residual_p95 > kMirrorMaxResidual) {
    set.notes.push_back(target_path + ": not symmetric enough for mirrored examples (p95 residual above " +
                        std::to_string(100 * kMirrorMaxResidual) + "% of the diagonal); none made");
    return;
  }
  for (const auto& [e, k] : wanted) {
    const TrainingExample& from = examples[e];
    std::string name = output_name(source.names()[static_cast<size_t>(k)], names);
    Eigen::MatrixXd t = target.neutral.V + map.mirror_displacement(from.t_file - target.neutral.V, target.neutral.F);
    Eigen::MatrixXd t_welded = model.weld.to_welded_positions(t);
    set.mirrored.emplace_back(from.name, name);
    set.notes.push_back("mirrored example: '" + name + "' from '" + from.name + "' (" +
                        (mirror == MirrorUse::blend ? "also blended into other shapes" : "its own shape only") + ")");
    order.push_back(target.shape_count() + static_cast<int>(e));
    examples.push_back({k, std::move(name), std::move(t), std::move(t_welded), from.name});
  }
}

}  // namespace

TrainingSet select_training_set(const ShapeSource& source, const BlendshapeSet& target, const std::string& target_path,
                                const std::vector<NamePair>& names, const TargetModel& model,
                                const std::vector<std::string>& wanted, MirrorUse mirror, StageClock& clock) {
  for (const std::string& want : wanted)
    if (std::none_of(names.begin(), names.end(), [&](const NamePair& p) { return p.in_target && names_pair(p, want); }))
      throw InputError(target_path + ": --examples names '" + want +
                       "', which is no target shape paired with a source expression" +
                       did_you_mean_shape(want, target.names));
  auto chosen = [&](const NamePair& p) {
    return wanted.empty() ||
           std::any_of(wanted.begin(), wanted.end(), [&](const std::string& n) { return names_pair(p, n); });
  };

  TrainingSet set;
  std::vector<TrainingExample> examples;
  std::vector<int> order;  // blend order: the target file's morph-target order
  for (const NamePair& p : names) {
    const int k = source.find(p.source);
    // A pair that only names an output shape is no example.
    if (k < 0 || !p.in_target || !chosen(p)) continue;
    // A split pair (A+B) is the sum of both halves' displacements.
    Eigen::MatrixXd t = target.neutral.V;
    int first = target.shape_count();
    for (const std::string& part : p.target) {
      const int j = target.find(part);
      first = std::min(first, j);
      t += target.shapes[static_cast<size_t>(j)] - target.neutral.V;
    }
    std::string name = p.target.size() == 1 ? p.target.front() : p.source;
    Eigen::MatrixXd t_welded = model.weld.to_welded_positions(t);
    order.push_back(first);
    examples.push_back({k, std::move(name), std::move(t), std::move(t_welded), ""});
  }
  if (examples.empty())
    throw InputError(target_path +
                     ": no morph target matches a source expression; name the artist's examples "
                     "like the source's, or give --pairs");
  if (mirror != MirrorUse::off)
    add_mirrored_examples(examples, order, set, source, target, target_path, names, model, mirror, clock);

  std::vector<size_t> by_order(examples.size());
  std::iota(by_order.begin(), by_order.end(), size_t{0});
  std::stable_sort(by_order.begin(), by_order.end(), [&](size_t a, size_t b) { return order[a] < order[b]; });
  for (size_t i : by_order) set.examples.push_back(std::move(examples[i]));
  for (int m = 0; m < set.size(); ++m)
    if (!set.examples[static_cast<size_t>(m)].mirrored() || mirror == MirrorUse::blend) set.blended.push_back(m);
  return set;
}

TrainedMappings train_mappings(const TrainingSet& set, const ShapeSource& source, DeformationTransfer& transfer,
                               const TargetModel& model, KernelBackend& backend, StageClock& clock, bool decompose) {
  std::vector<Eigen::MatrixXd> shapes;
  for (const TrainingExample& e : set.examples) shapes.push_back(source.shape(e.source_index));
  TrainedMappings out;
  std::vector<Eigen::MatrixXd> t;
  for (Eigen::MatrixXd& D : transfer.transfer(shapes, -1).D) out.s.push_back(model.V0 + D);
  for (int m = 0; m < set.size(); ++m) {
    t.push_back(set.examples[static_cast<size_t>(m)].t);
    out.B.push_back(out.s[static_cast<size_t>(m)] - model.V0);
    out.E.push_back(t.back() - out.s[static_cast<size_t>(m)]);
  }
  // One example at a time: its two gradient fields (7.5 MB on ICT's full
  // head) are freed before the next's are made, so the memory is reused
  // instead of fresh for every example (fresh pages fault in at about 10 us
  // each on virtual machines).
  if (!decompose) return out;
  out.maps = clock.time("training", [&] {
    MappingDecomposition maps;
    for (int m = 0; m < set.size(); ++m) {
      const auto S = backend.deformation_gradients(model.rest, {out.s[static_cast<size_t>(m)]});
      const auto T = backend.deformation_gradients(model.rest, {t[static_cast<size_t>(m)]});
      MappingDecomposition one = backend.decompose_mappings(S, T);
      maps.quat.push_back(std::move(one.quat.front()));
      maps.log_sym.push_back(std::move(one.log_sym.front()));
      maps.flagged.push_back(std::move(one.flagged.front()));
    }
    return maps;
  });
  for (int m = 0; m < set.size(); ++m) {
    const auto flagged = std::count(out.maps.flagged[m].begin(), out.maps.flagged[m].end(), 1);
    if (flagged > 0)
      out.notes.push_back("example '" + set.examples[static_cast<size_t>(m)].name + "': " + std::to_string(flagged) +
                          " triangles have an inverted or degenerate mapping and are left uncorrected");
  }
  return out;
}

}  // namespace keysmith
