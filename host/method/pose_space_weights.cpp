#include "host/method/pose_space_weights.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "compute/math/parallel_for.h"
#include "compute/math/triangle_math.h"

namespace keysmith {
namespace {

// J(rest -> X) of triangle i, row-major into `out` (9 values).
void triangle_gradient(const RestFrames& rest, const Eigen::MatrixXd& X, Eigen::Index i, double* out) {
  const Eigen::MatrixXi& F = rest.F;
  const tri::Mat3 J =
      tri::triangle_frame(X.row(F(i, 0)).transpose(), X.row(F(i, 1)).transpose(), X.row(F(i, 2)).transpose()) *
      tri::unpack(rest.Vinv.row(i));
  for (int a = 0; a < 9; ++a) out[a] = J(a / 3, a % 3);
}

}  // namespace

PoseSpaceModel build_pose_space_model(const RestFrames& rest, const std::vector<Eigen::MatrixXd>& transferred,
                                      double width) {
  PoseSpaceModel model;
  model.examples = static_cast<int>(transferred.size());
  model.width = width;
  const Eigen::Index nF = rest.F.rows();
  model.gradients.setZero(nF, 9 * model.examples);
  model.evidence.setZero(nF);
  parallel_for(
      nF,
      [&](long i) {
        if (!rest.valid[static_cast<size_t>(i)]) return;
        double J[9];
        for (int m = 0; m < model.examples; ++m) {
          triangle_gradient(rest, transferred[static_cast<size_t>(m)], i, J);
          for (int a = 0; a < 9; ++a) model.gradients(i, 9 * m + a) = J[a];
        }
        // How far the farthest example's transfer moves this triangle from
        // rest: where none does (a triangle the transfer holds at rest, such
        // as a mouth interior no source triangle matches), the examples and
        // the neutral look alike and the kernel cannot tell them apart.
        double moved = 0;
        for (int m = 0; m < model.examples; ++m) {
          double d = 0;
          for (int a = 0; a < 9; ++a) {
            const double e = model.gradients(i, 9 * m + a) - (a % 4 == 0 ? 1.0 : 0.0);
            d += e * e;
          }
          moved = std::max(moved, d);
        }
        model.evidence(i) = 1.0 - std::exp(-moved / (kPoseSpaceEvidenceWidth * kPoseSpaceEvidenceWidth));
      },
      1024);
  return model;
}

Eigen::MatrixXd pose_space_weights(const PoseSpaceModel& model, const RestFrames& rest, const Eigen::MatrixXd& X) {
  const Eigen::Index nF = rest.F.rows();
  const int P = model.examples;
  Eigen::MatrixXd W = Eigen::MatrixXd::Zero(nF, P);
  parallel_for(
      nF,
      [&](long i) {
        // No evidence: the mix keeps the region weights, whatever these are.
        if (!rest.valid[static_cast<size_t>(i)] || !(model.evidence(i) >= kNoPoseSpaceEvidence)) return;
        double J[9];
        triangle_gradient(rest, X, i, J);
        thread_local std::vector<double> row;
        row.resize(static_cast<size_t>(P));
        pose_space_row(model, i, J, row.data());
        for (int m = 0; m < P; ++m) W(i, m) = row[static_cast<size_t>(m)];
      },
      1024);
  return W;
}

void mix_pose_space_weights(Eigen::MatrixXd& region, const Eigen::MatrixXd& pose, const PoseSpaceModel& model,
                            double share) {
  for (Eigen::Index i = 0; i < region.rows(); ++i) {
    if (!(model.evidence(i) >= kNoPoseSpaceEvidence)) continue;
    const double s = share * model.evidence(i);
    region.row(i) = (1.0 - s) * region.row(i) + s * pose.row(i);
  }
}

}  // namespace keysmith
