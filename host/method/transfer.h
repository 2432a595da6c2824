// Deformation transfer (docs/method.md §1, Sumner & Popović 2004): the
// source's per-triangle deformation gradients Q_j, carried through the
// triangle correspondence onto the target neutral by solving
//   min over X'  sum over rows (j, i) of || Q_j - T_i(X') ||_F^2,
// whose normal equations A^T A X' = A^T F are factored once per target and
// correspondence; every expression is then one back-substitution.
//
// `DeformationTransfer` is the solver object (factor once, transfer many, in
// batches: the kernel half and the host half run separately so that a batch's
// solves can overlap the next batch's kernels); `transfer_shapes` is the
// one-call form.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "compute/kernels.h"
#include "host/core/mesh.h"
#include "host/method/correspondence/correspondence.h"
#include "host/method/keyshape_solve.h"
#include "host/method/stage_clock.h"
#include "host/method/target_model.h"

namespace keysmith {

class DeformationTransfer {
 public:
  // Aligns `source` into the target's frame through `given` (null: the
  // identity correspondence, which needs the same topology: InputError naming
  // `source_path` otherwise), builds the energy rows and factors their system,
  // or reuses the target's identity system when the rows are the identity.
  // `source` and `target` must outlive this object.
  DeformationTransfer(const BlendshapeSet& source, const std::string& source_path, const TargetModel& target,
                      const std::string& target_path, const Correspondence* given, StageClock& clock);

  // What a user should know: degenerate source triangles, the correspondence's kind.
  const std::vector<std::string>& notes() const { return notes_; }
  const PoissonSystem& system() const { return own_system_ ? *own_system_ : *target_.identity_system; }
  const TrianglePairs& rows() const { return rows_; }

  // The kernel half of a batch: the source shapes aligned into the target's
  // frame, their gradients Q (#F(source) x 9) and the right-hand sides A^T F.
  struct Prepared {
    std::vector<Eigen::MatrixXd> aligned, Q, rhs;
  };
  Prepared right_hand_sides(KernelBackend& backend, const std::vector<int>& source_indices) const;

  // The host half: one keyshape per shape (welded target positions), each
  // piece following the source's own displacement carried to the target,
  // which is returned too (welded, #V x 3).
  struct Transferred {
    std::vector<Keyshape> shapes;
    std::vector<Eigen::MatrixXd> carried;
  };
  Transferred solve(const Prepared& prepared) const;

  // Both halves in turn.
  Transferred run(KernelBackend& backend, const std::vector<int>& source_indices) const {
    return solve(right_hand_sides(backend, source_indices));
  }

  // A source displacement (#V(source) x 3, aligned frame) carried to the
  // welded target vertices through the correspondence's vertex points.
  Eigen::MatrixXd carry(const Eigen::MatrixXd& source_displacement) const;

 private:
  const BlendshapeSet& source_;
  const TargetModel& target_;
  StageClock& clock_;
  Correspondence correspondence_;
  Eigen::MatrixXd S0_;  // aligned source neutral
  RestFrames source_rest_;
  TrianglePairs rows_;
  Eigen::MatrixXi welded_source_;  // correspondence_.vertex_source on welded target vertices
  Eigen::MatrixXd welded_weight_;
  std::unique_ptr<PoissonSystem> own_system_;
  std::vector<std::string> notes_;
};

// One call: every expression of `source` transferred onto `target`'s neutral
// (`correspondence` null: the identity), in the target file's vertex order.
std::vector<Eigen::MatrixXd> transfer_shapes(const BlendshapeSet& source, const BlendshapeSet& target,
                                             KernelBackend& backend, const Correspondence* correspondence = nullptr);

}  // namespace keysmith
