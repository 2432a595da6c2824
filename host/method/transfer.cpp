#include "host/method/transfer.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "compute/math/parallel_for.h"
#include "host/core/mesh.h"

namespace keysmith {

DeformationTransfer::DeformationTransfer(const Mesh& source_neutral, const std::string& source_path,
                                         const TargetModel& target, const std::string& target_path,
                                         const Correspondence* given, KernelBackend& backend, StageClock& clock)
    : target_(target), clock_(clock), source_file_neutral_(source_neutral.V) {
  const BlendshapeSet& target_set = *target.set;
  clock.time("prepare source", [&] {
    correspondence_ =
        given ? *given : identity_correspondence(source_neutral, target_set.neutral, source_path, target_path);
    S0_ = correspondence_.align(source_neutral.V);
    Eigen::MatrixXi SF = source_neutral.F;
    // Rows that keep a target triangle's rest shape (Correspondence::kKeepRest)
    // follow one more source triangle, on three vertices of their own that no
    // expression moves: its gradient is the identity in every shape, so every
    // backend's chains serve these rows as they serve the others.
    int keep_rest = -1;
    if ((correspondence_.source_triangle.array() == Correspondence::kKeepRest).any()) {
      const Eigen::Index n = S0_.rows();
      const double edge = std::max(0.01 * bounding_box_diagonal(S0_), 1e-9);  // any size: it never deforms
      S0_.conservativeResize(n + 3, 3);
      S0_.row(n) = S0_.row(0);
      S0_.row(n + 1) = S0_.row(0) + Eigen::RowVector3d(edge, 0, 0);
      S0_.row(n + 2) = S0_.row(0) + Eigen::RowVector3d(0, edge, 0);
      SF.conservativeResize(SF.rows() + 1, 3);
      SF.row(SF.rows() - 1) << static_cast<int>(n), static_cast<int>(n + 1), static_cast<int>(n + 2);
      keep_rest = static_cast<int>(SF.rows() - 1);
      still_vertices_ = 3;
    }
    source_rest_ = compute_rest_frames(S0_, SF);
    rows_ = energy_rows(correspondence_, source_rest_, target.rest, target.weld.welded_count(), keep_rest);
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
  if (!given) {
    // Same topology in another frame (units, axes): say so, since the motion
    // is then carried scaled and turned.
    const double degrees =
        std::acos(std::clamp(0.5 * (correspondence_.rotation.trace() - 1.0), -1.0, 1.0)) * 180.0 / std::numbers::pi;
    if (std::abs(std::log(correspondence_.scale)) > std::log(1.1) || degrees > 5.0) {
      char text[160];
      std::snprintf(text, sizeof text, "%.4g times the source's size, turned %.0f degrees", correspondence_.scale,
                    degrees);
      notes_.push_back(target_path + ": " + text + "; the source's motion is carried into its frame");
    }
  }
  const TrianglePairs& identity = target.identity_rows;
  const bool same_rows =
      rows_.rows() == identity.rows() && rows_.source == identity.source && rows_.target == identity.target;
  if (!same_rows)
    own_system_ = clock.time("factor", [&] { return std::make_unique<PoissonSystem>(target.V0, target.rest, rows_); });
  chain_ = backend.transfer_chain(TransferChainData{&source_rest_, &S0_, &target.rest, &rows_});
}

DeformationTransfer::Batch DeformationTransfer::transfer(const std::vector<Eigen::MatrixXd>& shapes,
                                                         int residual_samples) {
  Batch out;
  const size_t count = shapes.size();
  // The source displacement in the target's frame: the similarity's linear
  // part applied to S - S0 (its translation cancels), exact for the identity.
  std::vector<Eigen::MatrixXd> source_D(count);
  out.carried.resize(count);
  const Eigen::Matrix3d linear = correspondence_.scale * correspondence_.rotation;
  parallel_for(
      static_cast<long>(count),
      [&](long k) {
        source_D[k] = (shapes[k] - source_file_neutral_) * linear.transpose();
        if (still_vertices_ > 0) {  // the keep-rest triangle's corners never move
          source_D[k].conservativeResize(source_D[k].rows() + still_vertices_, 3);
          source_D[k].bottomRows(still_vertices_).setZero();
        }
        out.carried[k] = carry(source_D[k]);
      },
      1);
  clock_.time("transfer rhs", [&] {
    chain_->rhs(source_D, out.D);
    return 0;
  });
  clock_.time("transfer solve", [&] {
    solve_keyshapes(system(), out.D, out.carried);
    return 0;
  });
  out.residual.assign(count, 0.0);
  if (residual_samples < 0) return out;
  clock_.time("residuals", [&] {
    parallel_for(
        static_cast<long>(count),
        [&](long k) {
          const Eigen::MatrixXd S = S0_ + source_D[k];
          const Eigen::MatrixXd X = target_.V0 + out.D[k];
          const Eigen::MatrixXi& SF = source_rest_.F;
          out.residual[k] = relative_residual(
              target_.rest, rows_, X,
              [&](int p) {
                const int j = rows_.source[p];
                return tri::Mat3(tri::triangle_frame(S.row(SF(j, 0)).transpose(), S.row(SF(j, 1)).transpose(),
                                                     S.row(SF(j, 2)).transpose()) *
                                 tri::unpack(source_rest_.Vinv.row(j)));
              },
              residual_samples);
        },
        1);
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
  DeformationTransfer transfer(source.neutral, "source", model, "target", correspondence, backend, clock);
  std::vector<Eigen::MatrixXd> out;
  for (Eigen::MatrixXd& D : transfer.transfer(source.shapes).D)
    out.push_back(model.weld.to_file_positions(model.V0 + D));
  return out;
}

}  // namespace keysmith
