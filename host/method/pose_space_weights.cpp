#include "host/method/pose_space_weights.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "compute/math/parallel_for.h"
#include "compute/math/triangle_math.h"

namespace keysmith {
namespace {

// Below this evidence a triangle's mix is its region weights to within 1e-12
// of their size: skipped, which spares the triangles no example's transfer
// moves at all (a full head's separate parts, held at rest) their gradients.
constexpr double kNoEvidence = 1e-12;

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
  const double inv_h2 = 1.0 / (model.width * model.width);
  parallel_for(
      nF,
      [&](long i) {
        // No evidence: the mix keeps the region weights, whatever these are.
        if (!rest.valid[static_cast<size_t>(i)] || model.evidence(i) < kNoEvidence) return;
        double J[9];
        triangle_gradient(rest, X, i, J);
        // Squared distances to the neutral (the identity) and to each example;
        // the exponentials are taken relative to the nearest, so that a
        // triangle far from all of them still gets finite weights.
        double d0 = 0;
        for (int a = 0; a < 9; ++a) {
          const double e = J[a] - (a % 4 == 0 ? 1.0 : 0.0);
          d0 += e * e;
        }
        const double* S = model.gradients.row(i).data();
        thread_local std::vector<double> distance;
        distance.resize(static_cast<size_t>(P));
        double* d = distance.data();
        double nearest = d0;
        for (int m = 0; m < P; ++m) {
          d[m] = 0;
          for (int a = 0; a < 9; ++a) {
            const double e = J[a] - S[9 * m + a];
            d[m] += e * e;
          }
          nearest = std::min(nearest, d[m]);
        }
        double sum = std::exp(-(d0 - nearest) * inv_h2);
        for (int m = 0; m < P; ++m) sum += (d[m] = std::exp(-(d[m] - nearest) * inv_h2));
        for (int m = 0; m < P; ++m) W(i, m) = d[m] / sum;
      },
      1024);
  return W;
}

void mix_pose_space_weights(Eigen::MatrixXd& region, const Eigen::MatrixXd& pose, const PoseSpaceModel& model,
                            double share) {
  for (Eigen::Index i = 0; i < region.rows(); ++i) {
    if (model.evidence(i) < kNoEvidence) continue;
    const double s = share * model.evidence(i);
    region.row(i) = (1.0 - s) * region.row(i) + s * pose.row(i);
  }
}

}  // namespace keysmith
