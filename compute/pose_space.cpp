#include "compute/pose_space.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace keysmith {

void pose_space_row(const PoseSpaceModel& model, Eigen::Index i, const double* J, double* p) {
  const int P = model.examples;
  const double inv_h2 = 1.0 / (model.width * model.width);
  double d0 = 0;
  for (int a = 0; a < 9; ++a) {
    const double e = J[a] - (a % 4 == 0 ? 1.0 : 0.0);
    d0 += e * e;
  }
  const double* S = model.gradients.row(i).data();
  double nearest = d0;
  for (int m = 0; m < P; ++m) {
    p[m] = 0;
    for (int a = 0; a < 9; ++a) {
      const double e = J[a] - S[9 * m + a];
      p[m] += e * e;
    }
    nearest = std::min(nearest, p[m]);
  }
  double sum = std::exp(-(d0 - nearest) * inv_h2);
  for (int m = 0; m < P; ++m) sum += (p[m] = std::exp(-(p[m] - nearest) * inv_h2));
  for (int m = 0; m < P; ++m) p[m] /= sum;
}

void mix_pose_space_row(const PoseSpaceModel& model, Eigen::Index i, const double* J, double share, double* w,
                        Eigen::Index stride) {
  if (!(model.evidence(i) >= kNoPoseSpaceEvidence) || share == 0) return;
  thread_local std::vector<double> p;
  p.resize(static_cast<size_t>(model.examples));
  pose_space_row(model, i, J, p.data());
  const double s = share * model.evidence(i);
  for (int m = 0; m < model.examples; ++m) {
    double& wm = w[m * stride];
    wm = (1.0 - s) * wm + s * p[static_cast<size_t>(m)];
  }
}

}  // namespace keysmith
