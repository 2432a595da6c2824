// The chains of compute/chains.h composed of single kernels: what a backend
// without fused chains runs, and, on the CPU reference, the oracle of the
// fused ones.
#include <algorithm>

#include "compute/chains.h"
#include "compute/math/parallel_for.h"
#include "compute/math/vertex_share.h"

namespace keysmith {
namespace {

// F - I for #F x 9 row-major gradients, in place; rows of degenerate rest
// triangles (all zero, no gradient) stay zero.
void subtract_identity(Eigen::MatrixXd& F, const std::vector<uint8_t>* valid) {
  for (Eigen::Index i = 0; i < F.rows(); ++i) {
    if (valid && !(*valid)[static_cast<size_t>(i)]) continue;
    F(i, 0) -= 1.0, F(i, 4) -= 1.0, F(i, 8) -= 1.0;
  }
}

class ComposedTransferChain final : public TransferChain {
 public:
  ComposedTransferChain(KernelBackend& kernels, const TransferChainData& data) : kernels_(kernels), data_(data) {}

  void rhs(const std::vector<Eigen::MatrixXd>& D, std::vector<Eigen::MatrixXd>& rhs) override {
    std::vector<Eigen::MatrixXd> X(D.size());
    for (size_t k = 0; k < D.size(); ++k) X[k] = *data_.source_positions + D[k];
    std::vector<Eigen::MatrixXd> Q = kernels_.deformation_gradients(*data_.source, X);
    for (Eigen::MatrixXd& q : Q) subtract_identity(q, &data_.source->valid);
    rhs = kernels_.gradient_rhs(*data_.target, *data_.rows, Q);
  }

 private:
  KernelBackend& kernels_;
  TransferChainData data_;
};

class ComposedRetargetChain final : public RetargetChain {
 public:
  ComposedRetargetChain(KernelBackend& kernels, const RetargetChainData& data) : kernels_(kernels), data_(data) {
    // Each vertex's mean over its triangles.
    Eigen::SparseMatrix<double, Eigen::RowMajor> share =
        vertex_triangle_share(data.target->F, data.target_positions->rows());
    share_.swap(share);  // swapped: Eigen 3.4's SparseMatrix has no move assignment
  }

  void rhs(const std::vector<Eigen::MatrixXd>& D, const std::vector<Eigen::MatrixXd>& W,
           const std::vector<uint8_t>& pose_space, std::vector<Eigen::MatrixXd>& rhs,
           std::vector<Eigen::MatrixXd>& vertex_weights) override {
    std::vector<Eigen::MatrixXd> X(D.size()), W_triangle(D.size());
    vertex_weights.resize(D.size());
    for (size_t k = 0; k < D.size(); ++k) X[k] = *data_.target_positions + D[k];
    const std::vector<Eigen::MatrixXd> J = kernels_.deformation_gradients(*data_.target, X);
    for (size_t k = 0; k < D.size(); ++k) {
      W_triangle[k] = triangle_weights(data_, W[k], uses_pose_space(data_, pose_space, k), J[k]);
      vertex_weights[k] = share_ * W_triangle[k];
    }
    std::vector<Eigen::MatrixXd> C = kernels_.blend_gradients(*data_.maps, W_triangle, J);
    for (Eigen::MatrixXd& c : C) subtract_identity(c, &data_.target->valid);
    rhs = kernels_.gradient_rhs(*data_.target, *data_.rows, C);
  }

 private:
  KernelBackend& kernels_;
  RetargetChainData data_;
  Eigen::SparseMatrix<double, Eigen::RowMajor> share_;
};

}  // namespace

Eigen::MatrixXd triangle_weights(const RetargetChainData& data, const Eigen::MatrixXd& W, bool pose_space,
                                 const Eigen::MatrixXd& J) {
  Eigen::MatrixXd W_triangle = *data.mixing * W;
  if (pose_space && data.pose && data.pose_share > 0) {
    // J is #F x 9 column-major: a row is copied out row-major.
    parallel_for(J.rows(), [&](long i) {
      double Ji[9];
      for (int a = 0; a < 9; ++a) Ji[a] = J(i, a);
      mix_pose_space_row(*data.pose, i, Ji, data.pose_share, &W_triangle(i, 0), W_triangle.rows());
    });
  }
  return W_triangle;
}

void triangle_weight_row(const RetargetChainData& data, const Eigen::MatrixXd& W, bool pose_space, Eigen::Index i,
                         const double* Ji, double* w) {
  // The sparse product's sums for row i, in its order.
  const Eigen::Index P = W.cols();
  for (Eigen::Index m = 0; m < P; ++m) w[m] = 0;
  for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(*data.mixing, i); it; ++it)
    for (Eigen::Index m = 0; m < P; ++m) w[m] += it.value() * W(it.col(), m);
  if (pose_space && data.pose && data.pose_share > 0) mix_pose_space_row(*data.pose, i, Ji, data.pose_share, w);
}

std::unique_ptr<TransferChain> composed_transfer_chain(KernelBackend& kernels, const TransferChainData& data) {
  return std::make_unique<ComposedTransferChain>(kernels, data);
}

std::unique_ptr<RetargetChain> composed_retarget_chain(KernelBackend& kernels, const RetargetChainData& data) {
  return std::make_unique<ComposedRetargetChain>(kernels, data);
}

std::unique_ptr<TransferChain> KernelBackend::transfer_chain(const TransferChainData& data) {
  return composed_transfer_chain(*this, data);
}

std::unique_ptr<RetargetChain> KernelBackend::retarget_chain(const RetargetChainData& data) {
  return composed_retarget_chain(*this, data);
}

}  // namespace keysmith
