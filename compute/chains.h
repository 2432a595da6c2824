// The two per-shape chains of the batch loop (docs/method.md §1, §3-§5), as a
// backend runs them: everything between a shape's displacement and the
// right-hand side of its solve, fused, so that the intermediate per-triangle
// fields (gradients, blend weights, blended mappings) never leave the backend
// (on a GPU: never leave the device) and only right-hand sides come back.
//
// Displacement form. A shape X = X0 + D is solved for its displacement D: the
// right-hand sides here are A^T (F - I), the part of A^T F that the rest shape
// does not already satisfy (A^T I = A^T A X0 for any rows), and the solve keeps
// held vertices at zero displacement. It is the same minimiser, but float
// kernels then round the *change* of each gradient instead of the gradient
// itself, which keeps a float backend within 1e-6 of the double reference on
// a full head (docs/method.md, "Where the work runs").
//
// A chain object holds its backend's copy of the job's static data (rest
// frames, rows, mappings, mixing) and scratch space; one thread uses it at a
// time. Storage conventions are those of compute/kernels.h.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <memory>
#include <vector>

#include "compute/kernels.h"
#include "compute/pose_space.h"

namespace keysmith {

// The static data of a transfer (§1): the aligned source's rest frames and
// positions, the target's rest frames and the energy rows between them.
struct TransferChainData {
  const RestFrames* source = nullptr;
  const Eigen::MatrixXd* source_positions = nullptr;  // aligned source neutral, #V(source) x 3
  const RestFrames* target = nullptr;
  const TrianglePairs* rows = nullptr;
};

class TransferChain {
 public:
  virtual ~TransferChain() = default;
  // For each source displacement D[k] (#V(source) x 3, in the target's frame)
  // the transfer's right-hand side in displacement form, rhs[k] = A^T (Q - I)
  // (#V(target) x 3), with Q the gradients of source_positions + D[k] and
  // row p of A the gradient operator of target triangle rows.target[p].
  virtual void rhs(const std::vector<Eigen::MatrixXd>& D, std::vector<Eigen::MatrixXd>& rhs) = 0;
};

// The static data of the retarget's blend (§3-§5) on the target's identity
// rows: the training mappings and how region weights become triangle weights.
struct RetargetChainData {
  const RestFrames* target = nullptr;
  const Eigen::MatrixXd* target_positions = nullptr;  // the target's rest positions X0, #V x 3
  const TrianglePairs* rows = nullptr;                // the identity rows of the target
  const MappingDecomposition* maps = nullptr;         // P examples
  // #F x #regions, rows summing to 1: triangle i blends with mixing.row(i) * W.
  const Eigen::SparseMatrix<double, Eigen::RowMajor>* mixing = nullptr;
  // The pose-space weights (compute/pose_space.h), or none: for the shapes a
  // call marks, each triangle's weights mixing.row(i) * W are mixed with its
  // pose-space weights at this share (mix_pose_space_row, J the gradient of
  // the shape's transfer X0 + D).
  const PoseSpaceModel* pose = nullptr;
  double pose_share = 0;
};

class RetargetChain {
 public:
  virtual ~RetargetChain() = default;
  // For each shape k with transferred displacement D[k] (#V x 3) and region
  // weights W[k] (#regions x P): rhs[k] = A^T (Blend_i J_i - I) (#V x 3),
  // with J_i the gradient of X0 + D[k] on triangle i and Blend_i blended with
  // the triangle weights mixing.row(i) * W[k], mixed with the pose-space
  // weights where pose_space[k] is nonzero (pose_space empty or all zero, or
  // no model: the region weights alone); and vertex_weights[k] (#V x P),
  // each vertex's mean of its triangles' weights (vertex_triangle_share), which
  // the keyshape's translation anchor blends the examples' corrections with.
  virtual void rhs(const std::vector<Eigen::MatrixXd>& D, const std::vector<Eigen::MatrixXd>& W,
                   const std::vector<uint8_t>& pose_space, std::vector<Eigen::MatrixXd>& rhs,
                   std::vector<Eigen::MatrixXd>& vertex_weights) = 0;
  // The region weights alone.
  void rhs(const std::vector<Eigen::MatrixXd>& D, const std::vector<Eigen::MatrixXd>& W,
           std::vector<Eigen::MatrixXd>& rhs, std::vector<Eigen::MatrixXd>& vertex_weights) {
    this->rhs(D, W, {}, rhs, vertex_weights);
  }
};

// Whether shape k of a call mixes in the pose-space weights, for a chain
// that has a model (and a share above 0) or not.
inline bool uses_pose_space(bool has_model, const std::vector<uint8_t>& pose_space, size_t k) {
  return has_model && k < pose_space.size() && pose_space[k] != 0;
}
inline bool uses_pose_space(const RetargetChainData& data, const std::vector<uint8_t>& pose_space, size_t k) {
  return uses_pose_space(data.pose && data.pose_share > 0, pose_space, k);
}

// The triangle weights of one shape, the one composition every reference of
// the retarget chain uses (the composed chain below, the host's residual
// report, the tests): mixing * W (#F x P, column-major), and where
// `pose_space` (and a model) the pose-space weights mixed into each row at
// data.pose_share (mix_pose_space_row), from J, the gradients of X0 + D
// (#F x 9 as deformation_gradients gives them; not read otherwise).
Eigen::MatrixXd triangle_weights(const RetargetChainData& data, const Eigen::MatrixXd& W, bool pose_space,
                                 const Eigen::MatrixXd& J);
// Triangle i's row of it (P values into w), from its gradient Ji (9 values,
// row-major): the same sums in the same order.
void triangle_weight_row(const RetargetChainData& data, const Eigen::MatrixXd& W, bool pose_space, Eigen::Index i,
                         const double* Ji, double* w);

// The chains as compositions of a backend's single kernels (compute/kernels.h):
// gradients of the absolute shape, minus the identity, then the right-hand
// side. Every backend has them (KernelBackend's default chains); the CPU
// reference's are the oracle of the fused ones. `kernels` and `data` must
// outlive the chain.
std::unique_ptr<TransferChain> composed_transfer_chain(KernelBackend& kernels, const TransferChainData& data);
std::unique_ptr<RetargetChain> composed_retarget_chain(KernelBackend& kernels, const RetargetChainData& data);

}  // namespace keysmith
