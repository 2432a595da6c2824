// Region blend weights (docs/method.md §3): per region r, the weights w_r of the
// training examples that best reproduce an expression's displacement there,
//   min over w  || v_r - B_r w ||^2  =  min  w^T G w - 2 b^T w + v^T v,
// with the Gram matrix G = B_r^T B_r (P x P, precomputed once per training set)
// and b = B_r^T v_r (from the region_sums kernel).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace keysmith {

enum class WeightSolve {
  bounded,  // box-constrained least squares, 0 <= w <= 1 (default; the paper's future work)
  clamped,  // the paper's unconstrained solve, then clamped to [0, 1]
};
WeightSolve parse_weight_solve(const std::string& name);  // "bounded" | "clamped"; throws std::invalid_argument
const char* to_string(WeightSolve solve);

// min 0.5 w^T G w - b^T w subject to lo <= w <= hi, G symmetric positive
// semi-definite, by a primal active-set method (as Stark & Parker's BVLS): exact
// at its end, and P is small (about 5). A tiny ridge (1e-12 of G's mean diagonal)
// makes the solution unique when an example does not move a region at all; such
// a weight then goes to zero.
Eigen::VectorXd solve_box_qp(const Eigen::MatrixXd& G, const Eigen::VectorXd& b, double lo = 0.0, double hi = 1.0);

// The Tikhonov term of retarget's region weight solve (and of suggest's
// scoring of it), relative to the region's own Gram scale (mean diagonal):
// bounds the condition number of G_r at about 1e5, so that the split of
// weight between two examples nearly alike in a region is well defined and
// the float backends, whose transfers round differently, get the same
// weights: results within 1.3e-6 of the diagonal of the double reference on
// MakeHuman -> ICT face at this ridge, 6.1e-6 at 1e-6
// (tests/method/test_cross_character_parity.cpp). Chosen on the validation
// half (EVALUATION.md): the largest ridge within 1% of the best (0.4870%
// against 0.4844% at 0; 0.4934% at the former 1e-4, set when the GPU summed
// the regions in float).
inline constexpr double kRegionWeightRidge = 1e-5;

// G with every negative entry off the diagonal set to zero: two examples that
// move a region in opposing directions are fitted as if they were unrelated.
// With an example and its mirror image both in the blend (--mirror blend:
// mouthLeft and mouthRight, whose mid-face regions move nearly opposite ways),
// the weight fit otherwise explains a small motion that both share by adding
// the two at half weight each, where their displacements cancel and their
// corrections do not: a 15% spike in cheekPuff on MakeHuman -> ICT face
// (EVALUATION.md). An exact match of one example keeps its weight 1 (its
// right-hand side b is G's own column, whose opposing entries the bounds then
// hold at 0). Should the result not be positive semi-definite, the diagonal
// is raised by its most negative eigenvalue.
Eigen::MatrixXd uncouple_opposed(const Eigen::MatrixXd& G);

// The weights of one region by the chosen solve, with a Tikhonov term
// `ridge` * |w|^2 added (absolute, in the units of G). Where two examples
// are nearly alike in a region, G is nearly singular and the split of weight
// between them is arbitrary: noise-driven, different between float and double
// backends, and smeared onto neighbours by soft borders. The ridge makes the
// split well defined and leaves well-conditioned regions
// as they are.
Eigen::VectorXd region_weights(const Eigen::MatrixXd& G, const Eigen::VectorXd& b, WeightSolve solve,
                               double ridge = 0.0);

// Relative residual of the fit, ||v - B w||^2 / ||v||^2 (0 when v = 0): near 1
// means the expression is unlike every example in that region (docs/method.md,
// "Far-from-examples report").
double fit_residual(const Eigen::MatrixXd& G, const Eigen::VectorXd& b, double vtv, const Eigen::VectorXd& w);

}  // namespace keysmith
