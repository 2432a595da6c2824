// The region model of the retarget (docs/method.md §3): per region r the
// Gram matrix G_r = B_r^T B_r of the examples' displacements s_M - T0 on the
// region's vertices, computed once; then per shape X the weights
//   w_r = argmin || v_r - B_r w ||,  0 <= w <= 1 (or clamped),
// from its sums b_r = B_r^T v_r, and the weights each triangle blends with:
// its region's row, or with soft borders a Gaussian mix of the regions
// around it.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <vector>

#include "compute/kernels.h"
#include "host/io/regions.h"
#include "host/method/region_weights.h"
#include "host/method/stage_clock.h"
#include "host/method/target_model.h"

namespace keysmith {

// Vertices of each region (a vertex of a region's triangle belongs to it; a
// vertex on a border belongs to both), each list in increasing order.
RegionVertices region_vertices(const Regions& regions, const Eigen::MatrixXi& F);

struct RegionModel {
  Regions regions;
  RegionVertices vertices;
  // The examples' displacements B (s_M - T0) as #V x 3P, row v holding
  // (B_0(v), B_1(v), ...): what region_sums reads.
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> B;
  // #F x #regions, rows summing to 1: triangle i blends with mixing.row(i) * W.
  Eigen::SparseMatrix<double, Eigen::RowMajor> mixing;
  std::vector<Eigen::MatrixXd> gram;  // per region, P x P over every example
  std::vector<int> blended;           // the examples a shape's blend may use
  // Per region, the Gram matrix restricted to them, with opposed examples
  // uncoupled (uncouple_opposed) when `uncouple` was asked for.
  std::vector<Eigen::MatrixXd> blended_gram;
  int examples() const { return gram.empty() ? 0 : static_cast<int>(gram.front().rows()); }
};

// `B` the examples' displacements s_M - T0 (welded, #V x 3 each), `blended`
// the ones a blend may use (TrainingSet::blended); `soft_border` the
// Gaussian's standard deviation as a fraction of the target's diagonal (0:
// hard borders); `uncouple` for a blend that holds mirrored examples
// (MirrorUse::blend).
RegionModel build_region_model(const Regions& regions, const TargetModel& target, const std::vector<Eigen::MatrixXd>& B,
                               const std::vector<int>& blended, double soft_border, bool uncouple, StageClock& clock);

// The §3 sums of one shape with displacement D (#V x 3, welded): for region r,
// Btv(r, m) = <B_r column m, v_r> and vtv(r) = <v_r, v_r>. In double on the
// host, one pass over the regions' vertices, for every backend alike, so that
// all backends blend a shape with the same weights.
RegionSums region_sums(const RegionModel& model, const Eigen::MatrixXd& D);

// A region is far from every example for a shape when the examples' best
// blend leaves more than half of the shape's motion there unexplained (the
// relative fit residual); a shape is reported when a quarter of its motion
// lies in such regions. The paper notes the method does not help there; on
// MakeHuman -> ICT the share did not predict the gain (EVALUATION.md), so the
// note says where the blend extrapolates, no more.
inline constexpr double kFarFitResidual = 0.5;
inline constexpr double kFarMotionShare = 0.25;

struct ShapeWeights {
  Eigen::MatrixXd W;             // #regions x P
  Eigen::VectorXd fit;           // #regions: relative residual of the fit
  Eigen::VectorXd motion;        // #regions: squared displacement v_r . v_r
  std::vector<int> far_regions;  // regions whose fit residual exceeds kFarFitResidual
  double far_motion_share = 0;   // share of the motion in them
};

// The weights of one shape from its region sums. `training_example` >= 0: the
// shape is that example's own expression, which takes it alone (one-hot), so
// the chain f_M(s_M) -> t_M is exercised exactly (§2).
ShapeWeights fit_shape_weights(const RegionModel& model, const RegionSums& sums, int training_example,
                               WeightSolve solve);

// The weights each triangle blends with (#F x P): mixing * W. The retarget
// chains compute them on the backend; this is their definition.
Eigen::MatrixXd triangle_weights(const RegionModel& model, const Eigen::MatrixXd& W);

}  // namespace keysmith
