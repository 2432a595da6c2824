#include "host/method/keyshape_solve.h"

#include <algorithm>
#include <cmath>

#include "compute/math/parallel_for.h"

namespace keysmith {
namespace {

// Shapes one thread solves together at most: the factor is read once per
// group (PoissonSystem::solve_displacements); smaller groups when there are
// more threads than groups of 8, so that every thread has work.
constexpr size_t kShapesPerTask = 8;

}  // namespace

void solve_keyshapes(const PoissonSystem& system, std::vector<Eigen::MatrixXd>& rhs,
                     const std::vector<Eigen::MatrixXd>& references) {
  const size_t threads = static_cast<size_t>(ThreadPool::instance().threads());
  const size_t per_task =
      std::clamp<size_t>((rhs.size() + threads - 1) / std::max<size_t>(threads, 1), 1, kShapesPerTask);
  const size_t tasks = (rhs.size() + per_task - 1) / per_task;
  parallel_for(
      static_cast<long>(tasks),
      [&](long t) {
        const size_t first = static_cast<size_t>(t) * per_task;
        const size_t last = std::min(rhs.size(), first + per_task);
        std::vector<Eigen::MatrixXd> group(std::make_move_iterator(rhs.begin() + static_cast<long>(first)),
                                           std::make_move_iterator(rhs.begin() + static_cast<long>(last)));
        system.solve_displacements(group);
        std::vector<double> scratch;
        for (size_t k = first; k < last; ++k) {
          rhs[k] = std::move(group[k - first]);
          anchor_displacement(rhs[k], references[k], system, scratch);
        }
      },
      1);
}

double relative_residual(const RestFrames& target, const TrianglePairs& rows, const Eigen::MatrixXd& X,
                         const RowGradient& F, int samples) {
  const int stride = samples > 0 ? std::max(1, rows.rows() / samples) : 1;
  double r2 = 0, f2 = 0;
  for (int p = 0; p < rows.rows(); p += stride) {
    const int i = rows.target[p];
    tri::Vec3 g[3];
    tri::gradient_operator(tri::unpack(target.Vinv.row(i)), g[0], g[1], g[2]);
    tri::Mat3 J = tri::Mat3::Zero();
    for (int c = 0; c < 3; ++c) J += X.row(target.F(i, c)).transpose() * g[c].transpose();
    const tri::Vec3 nrm = target.normal.row(i).transpose();
    const tri::Mat3 plane = tri::Mat3::Identity() - nrm * nrm.transpose();
    const tri::Mat3 Fp = F(p) * plane;
    r2 += (Fp - J).squaredNorm();
    f2 += Fp.squaredNorm();
  }
  return f2 > 0 ? std::sqrt(r2 / f2) : std::sqrt(r2);
}

Eigen::MatrixXd blended_reference(const Eigen::MatrixXd& transferred, const Eigen::MatrixXd& Wv,
                                  const std::vector<Eigen::MatrixXd>& E) {
  Eigen::MatrixXd reference = transferred;
  for (size_t m = 0; m < E.size(); ++m) reference += Wv.col(static_cast<Eigen::Index>(m)).asDiagonal() * E[m];
  return reference;
}

}  // namespace keysmith
