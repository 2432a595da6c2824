// Pose-space weights (docs/method.md, "Pose-space weights"): per triangle,
// the examples weighted by how closely the shape's transferred gradient there
// resembles each example's, the neutral counting as one more example whose
// correction is the identity. A kernel (Nadaraya-Watson) regression over the
// examples in the space of deformation gradients, as pose-space deformation
// interpolates corrections over poses (Lewis, Cordner and Fong 2000), but per
// triangle. Each triangle's blend weights are this share of the pose-space
// weights and the rest the region weights (§3): the region fit decides which
// examples a part of the face resembles as a whole, the pose-space weights
// add each example's correction wherever the shape locally deforms like it,
// with weights that are positive, so that no two examples cancel.
#pragma once

#include "keysmith/options.h"

#include <Eigen/Core>
#include <vector>

#include "compute/kernels.h"
#include "compute/pose_space.h"

namespace keysmith {

// The kernel's width h in gradient units (the Frobenius distance between
// deformation gradients, which have no units): k = exp(-|J - S|^2 / h^2).
// Chosen on the validation halves of MakeHuman -> ICT face (EVALUATION.md,
// "How the defaults were chosen"): widths 0.4-0.7 at shares 0.4-0.6 scored
// within 1% of each other. The share was then chosen on three validation
// halves (scripts/choose_defaults.sh): 0.5.
inline constexpr double kPoseSpaceWidth = 0.5;
// The default share of the pose-space weights in each triangle's blend
// weights (JobOptions::pose_space_share); 0 gives the paper's region weights.
inline constexpr double kPoseSpaceShare = defaults::pose_space;  // include/keysmith/options.h
// Where no example's transfer deforms a triangle (the farthest within about
// this distance of the identity), the kernel cannot tell the examples from
// the neutral and would give each the same weight whatever the shape does;
// such a triangle takes its region weights instead, through
// PoseSpaceModel::evidence (compute/pose_space.h). A tenth of the kernel's width: on the spike
// character (a mouth interior the transfer holds at rest) retarget's
// validation error is 0.3102% without this, 0.2229% with it, 0.2344% with the
// region weights alone; 0.02-0.2 score within 1% of each other there and on
// the mean of the two MakeHuman sets' validation halves.
inline constexpr double kPoseSpaceEvidenceWidth = 0.05;

// `rest` the target's frames (welded), `transferred` the examples' plain
// transfers s_M as positions (#V x 3 each, TrainedMappings::s).
PoseSpaceModel build_pose_space_model(const RestFrames& rest, const std::vector<Eigen::MatrixXd>& transferred,
                                      double width = kPoseSpaceWidth);

// The #F x P pose-space weights of the shape whose transfer is X (#V x 3
// positions): row i is pose_space_row of J = J(T0 -> X) on triangle i, so
// each row sums to less than 1, the rest being the neutral's share. A
// triangle without evidence (a degenerate rest triangle among them) gets
// zero weights. The retarget chains compute these themselves; this is the
// whole field at once, for tests and studies.
Eigen::MatrixXd pose_space_weights(const PoseSpaceModel& model, const RestFrames& rest, const Eigen::MatrixXd& X);

// Per triangle i, with s = share * model.evidence(i):
// (1 - s) * region + s * pose, in place in `region` (#F x P).
void mix_pose_space_weights(Eigen::MatrixXd& region, const Eigen::MatrixXd& pose, const PoseSpaceModel& model,
                            double share);

}  // namespace keysmith
