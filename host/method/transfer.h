// Deformation transfer (docs/method.md §1, Sumner & Popović 2004): the
// source's per-triangle deformation gradients Q_j, carried through the
// triangle correspondence onto the target neutral by solving
//   min over X'  sum over rows (j, i) of || Q_j - T_i(X') ||_F^2,
// whose normal equations A^T A X' = A^T F are factored once per target and
// correspondence; every expression is then a back-substitution, many
// expressions at a time, in displacement form (compute/chains.h).
//
// `DeformationTransfer` is the solver object (factor once, transfer batch after
// batch); `transfer_shapes` is the one-call form.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "compute/chains.h"
#include "compute/kernels.h"
#include "host/core/mesh.h"
#include "host/method/correspondence/correspondence.h"
#include "host/method/keyshape_solve.h"
#include "host/method/stage_clock.h"
#include "host/method/target_model.h"

namespace keysmith {

class DeformationTransfer {
 public:
  // Aligns the source neutral into the target's frame through `given` (null:
  // the identity correspondence, which needs the same topology: InputError
  // naming `source_path` otherwise), builds the energy rows and factors their
  // system, or reuses the target's identity system when the rows are the
  // identity; sets up `backend`'s transfer chain. `target`, `backend` and
  // `clock` must outlive this object.
  DeformationTransfer(const Mesh& source_neutral, const std::string& source_path, const TargetModel& target,
                      const std::string& target_path, const Correspondence* given, KernelBackend& backend,
                      StageClock& clock);
  DeformationTransfer(const DeformationTransfer&) = delete;
  DeformationTransfer& operator=(const DeformationTransfer&) = delete;

  // What a user should know: degenerate source triangles, the correspondence's kind.
  const std::vector<std::string>& notes() const { return notes_; }
  const PoissonSystem& system() const { return own_system_ ? *own_system_ : *target_.identity_system; }
  const TrianglePairs& rows() const { return rows_; }

  struct Batch {
    // Welded displacement of each result from the target's rest positions,
    // each piece following `carried`.
    std::vector<Eigen::MatrixXd> D;
    // The source's own displacement carried to the welded target vertices.
    std::vector<Eigen::MatrixXd> carried;
    // Relative residual of each solve, on about `residual_samples` rows (all
    // rows for 0; not measured, zero, for a negative count).
    std::vector<double> residual;
  };
  // Transfers source shapes (absolute positions, #V(source) x 3 each, in the
  // source file's frame) onto the target. Results do not depend on how the
  // shapes are batched. Not to be called from two threads at once.
  Batch transfer(const std::vector<Eigen::MatrixXd>& shapes, int residual_samples = 512);

  // A source displacement (#V(source) x 3, aligned frame) carried to the
  // welded target vertices through the correspondence's vertex points.
  Eigen::MatrixXd carry(const Eigen::MatrixXd& source_displacement) const;

 private:
  const TargetModel& target_;
  StageClock& clock_;
  Correspondence correspondence_;
  Eigen::MatrixXd source_file_neutral_;  // the source neutral as read
  Eigen::MatrixXd S0_;      // the same aligned into the target's frame (and the keep-rest triangle's corners)
  int still_vertices_ = 0;  // those corners: 3 when rows keep a target triangle at rest, else 0
  RestFrames source_rest_;
  TrianglePairs rows_;
  Eigen::MatrixXi welded_source_;  // correspondence_.vertex_source on welded target vertices
  Eigen::MatrixXd welded_weight_;
  std::unique_ptr<PoissonSystem> own_system_;
  std::unique_ptr<TransferChain> chain_;
  std::vector<std::string> notes_;
};

// One call: every expression of `source` transferred onto `target`'s neutral
// (`correspondence` null: the identity), in the target file's vertex order.
std::vector<Eigen::MatrixXd> transfer_shapes(const BlendshapeSet& source, const BlendshapeSet& target,
                                             KernelBackend& backend, const Correspondence* correspondence = nullptr);

}  // namespace keysmith
