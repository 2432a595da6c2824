// The pose-space weights as the retarget chains compute them (docs/method.md,
// "Pose-space weights"; host/method/pose_space_weights.h builds the model and
// chooses its constants): per triangle, a kernel regression over the examples
// in the space of deformation gradients, mixed into the triangle's region
// weights. Every chain forms each triangle's gradient J anyway, so the kernel
// runs there, beside the blend it feeds; this file is its double reference,
// which the composed chain and the host's residual report run, and which the
// fused chains (compute/cpu/cpu_backend.cpp, shaders/retarget_changes.comp)
// mirror in float.
#pragma once

#include <Eigen/Core>

namespace keysmith {

struct PoseSpaceModel {
  // #F x 9P: row i holds the transferred gradient S_m of triangle i for each
  // example m, row-major 3 x 3 blocks; stored by rows, so that a triangle's
  // examples are read together.
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> gradients;
  // #F, in [0, 1): how much the kernel has to go on in triangle i (1 - exp(-
  // max over m of |S_m - I|^2 / e^2), host/method/pose_space_weights.h); 0
  // on a degenerate rest triangle.
  Eigen::VectorXd evidence;
  int examples = 0;
  double width = 0;  // the kernel's h: k = exp(-|J - S|^2 / h^2)
};

// Below this evidence a triangle's mix is its region weights to within 1e-12
// of their size: skipped, which spares the triangles no example's transfer
// moves at all (a full head's separate parts, held at rest) their kernel.
inline constexpr double kNoPoseSpaceEvidence = 1e-12;

// The P pose-space weights of triangle i whose transferred gradient is J
// (row-major 3 x 3), into p:
//   k_0 = exp(-|J - I|^2 / h^2),  k_m = exp(-|J - S_m|^2 / h^2),
//   p_m = k_m / (k_0 + sum over n of k_n),
// the exponentials taken relative to the nearest, so that a triangle far from
// all of them still gets finite weights.
void pose_space_row(const PoseSpaceModel& model, Eigen::Index i, const double* J, double* p);

// The mix of triangle i's P weights w (w[m * stride]: a row of a
// column-major #F x P matrix has stride #F) with its pose-space weights:
// (1 - s) w + s p, s = share * evidence(i), p as above; unchanged where the
// evidence is below kNoPoseSpaceEvidence.
void mix_pose_space_row(const PoseSpaceModel& model, Eigen::Index i, const double* J, double share, double* w,
                        Eigen::Index stride = 1);

}  // namespace keysmith
