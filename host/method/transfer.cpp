#include "host/method/transfer.h"

#include <numeric>

namespace keysmith {

DeformationTransfer::DeformationTransfer(const BlendshapeSet& source, const std::string& source_path,
                                         const TargetModel& target, const std::string& target_path,
                                         const Correspondence* given, StageClock& clock)
    : source_(source), target_(target), clock_(clock) {
  const BlendshapeSet& target_set = *target.set;
  clock.time("prepare source", [&] {
    correspondence_ = given ? *given
                            : identity_correspondence(source.neutral.F, source.vertex_count(), target_set.neutral.F,
                                                      target_set.vertex_count(), source_path, target_path);
    S0_ = correspondence_.align(source.neutral.V);
    source_rest_ = compute_rest_frames(S0_, source.neutral.F);
    rows_ = energy_rows(correspondence_, source_rest_, target.rest, target.weld.welded_count());
    // The correspondence speaks of file vertices; the solve of welded ones.
    const Eigen::VectorXi& rep = target.weld.representative;
    welded_source_.resize(rep.size(), 3);
    for (Eigen::Index w = 0; w < rep.size(); ++w) welded_source_.row(w) = correspondence_.vertex_source.row(rep(w));
    welded_weight_ = target.weld.to_welded_positions(correspondence_.vertex_weight);
    return 0;
  });
  if (source_rest_.degenerate_count > 0)
    notes_.push_back(source_path + ": " + std::to_string(source_rest_.degenerate_count) +
                     " degenerate source triangles carry no gradient and were left out of the energy");
  if (given) notes_.push_back("correspondence: " + given->kind);
  const TrianglePairs& identity = target.identity_rows;
  const bool same_rows =
      rows_.rows() == identity.rows() && rows_.source == identity.source && rows_.target == identity.target;
  if (!same_rows)
    own_system_ = clock.time("factor", [&] { return std::make_unique<PoissonSystem>(target.V0, target.rest, rows_); });
}

DeformationTransfer::Prepared DeformationTransfer::right_hand_sides(KernelBackend& backend,
                                                                    const std::vector<int>& source_indices) const {
  Prepared p;
  p.aligned.reserve(source_indices.size());
  for (int k : source_indices) p.aligned.push_back(correspondence_.align(source_.shapes[static_cast<size_t>(k)]));
  p.Q = clock_.time("source gradients", [&] { return backend.deformation_gradients(source_rest_, p.aligned); });
  p.rhs = clock_.time("transfer rhs", [&] { return backend.gradient_rhs(target_.rest, rows_, p.Q); });
  return p;
}

DeformationTransfer::Transferred DeformationTransfer::solve(const Prepared& p) const {
  Transferred out;
  clock_.time("transfer solve", [&] {
    for (size_t b = 0; b < p.rhs.size(); ++b) {
      out.carried.push_back(carry(p.aligned[b] - S0_));
      out.shapes.push_back(
          solve_keyshape(system(), target_.V0, target_.rest, rows_, p.rhs[b], p.Q[b], out.carried.back()));
    }
    return 0;
  });
  return out;
}

Eigen::MatrixXd DeformationTransfer::carry(const Eigen::MatrixXd& D) const {
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(welded_source_.rows(), 3);
  for (Eigen::Index v = 0; v < welded_source_.rows(); ++v)
    for (int k = 0; k < 3; ++k)
      if (welded_weight_(v, k) != 0.0) out.row(v) += welded_weight_(v, k) * D.row(welded_source_(v, k));
  return out;
}

std::vector<Eigen::MatrixXd> transfer_shapes(const BlendshapeSet& source, const BlendshapeSet& target,
                                             KernelBackend& backend, const Correspondence* correspondence) {
  StageClock clock;
  const TargetModel model = prepare_target(target);
  const DeformationTransfer transfer(source, "source", model, "target", correspondence, clock);
  std::vector<int> all(static_cast<size_t>(source.shape_count()));
  std::iota(all.begin(), all.end(), 0);
  std::vector<Eigen::MatrixXd> out;
  for (Keyshape& k : transfer.run(backend, all).shapes) out.push_back(model.weld.to_file_positions(k.X));
  return out;
}

}  // namespace keysmith
