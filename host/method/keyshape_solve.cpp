#include "host/method/keyshape_solve.h"

namespace keysmith {

Keyshape solve_keyshape(const PoissonSystem& system, const Eigen::MatrixXd& V0, const RestFrames& rest,
                        const TrianglePairs& rows, const Eigen::MatrixXd& rhs, const Eigen::MatrixXd& gradients,
                        const Eigen::MatrixXd& reference) {
  Keyshape k;
  k.X = system.solve(rhs);
  anchor_translation(k.X, V0, reference, system.piece(), system.piece_count());
  k.residual = system.relative_residual(k.X, rest, rows, gradients);
  return k;
}

Eigen::MatrixXd blended_reference(const Eigen::MatrixXd& carried, const Eigen::MatrixXd& Wv,
                                  const std::vector<Eigen::MatrixXd>& E) {
  Eigen::MatrixXd reference = carried;
  for (size_t m = 0; m < E.size(); ++m) reference += Wv.col(static_cast<Eigen::Index>(m)).asDiagonal() * E[m];
  return reference;
}

}  // namespace keysmith
