#include "host/method/region_weights.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <stdexcept>
#include <vector>

namespace keysmith {

WeightSolve parse_weight_solve(const std::string& name) {
  if (name == "bounded") return WeightSolve::bounded;
  if (name == "clamped") return WeightSolve::clamped;
  throw std::invalid_argument("unknown weight solve '" + name + "' (expected bounded or clamped)");
}

const char* to_string(WeightSolve solve) { return solve == WeightSolve::bounded ? "bounded" : "clamped"; }

namespace {

Eigen::MatrixXd ridged(const Eigen::MatrixXd& G) {
  const Eigen::Index P = G.rows();
  const double mean_diag = P > 0 ? G.diagonal().mean() : 0.0;
  const double ridge = 1e-12 * (mean_diag > 0 ? mean_diag : 1.0);
  return G + ridge * Eigen::MatrixXd::Identity(P, P);
}

}  // namespace

Eigen::VectorXd solve_box_qp(const Eigen::MatrixXd& G_in, const Eigen::VectorXd& b, double lo, double hi) {
  const Eigen::Index P = b.size();
  const Eigen::MatrixXd G = ridged(G_in);
  enum State : char { at_lo, at_hi, free_var };
  std::vector<State> state(static_cast<size_t>(P), at_lo);
  Eigen::VectorXd w = Eigen::VectorXd::Constant(P, lo);

  // Each pass either finishes, frees one bound variable whose gradient points
  // inward, or binds at least one free variable; the objective never rises, so
  // the loop ends. The cap only guards against rounding cycles.
  for (int iter = 0; iter < 100 * static_cast<int>(P + 1); ++iter) {
    std::vector<Eigen::Index> F;
    for (Eigen::Index i = 0; i < P; ++i)
      if (state[static_cast<size_t>(i)] == free_var) F.push_back(i);

    // Minimiser over the free variables with the bound ones fixed.
    Eigen::VectorXd target = w;
    if (!F.empty()) {
      const auto nf = static_cast<Eigen::Index>(F.size());
      Eigen::MatrixXd GFF(nf, nf);
      Eigen::VectorXd rhs(nf);
      for (Eigen::Index a = 0; a < nf; ++a) {
        rhs(a) = b(F[a]);
        for (Eigen::Index j = 0; j < P; ++j)
          if (state[static_cast<size_t>(j)] != free_var) rhs(a) -= G(F[a], j) * w(j);
        for (Eigen::Index c = 0; c < nf; ++c) GFF(a, c) = G(F[a], F[c]);
      }
      const Eigen::VectorXd wF = GFF.ldlt().solve(rhs);
      for (Eigen::Index a = 0; a < nf; ++a) target(F[a]) = wF(a);
    }

    bool feasible = true;
    for (Eigen::Index i : F) feasible = feasible && target(i) >= lo && target(i) <= hi;
    if (feasible) {
      w = target;
      // KKT on the bound variables: at lo the gradient must be >= 0, at hi <= 0.
      const Eigen::VectorXd grad = G * w - b;
      Eigen::Index worst = -1;
      double worst_violation = 1e-14 * (1.0 + b.cwiseAbs().maxCoeff());
      for (Eigen::Index i = 0; i < P; ++i) {
        const State s = state[static_cast<size_t>(i)];
        const double violation = s == at_lo ? -grad(i) : s == at_hi ? grad(i) : 0.0;
        if (violation > worst_violation) worst_violation = violation, worst = i;
      }
      if (worst < 0) return w;
      state[static_cast<size_t>(worst)] = free_var;
      continue;
    }
    // Step from w toward the free minimiser until the first bound is hit.
    double alpha = 1.0;
    for (Eigen::Index i : F) {
      const double d = target(i) - w(i);
      if (target(i) < lo) alpha = std::min(alpha, (lo - w(i)) / d);
      if (target(i) > hi) alpha = std::min(alpha, (hi - w(i)) / d);
    }
    alpha = std::clamp(alpha, 0.0, 1.0);
    for (Eigen::Index i : F) {
      w(i) += alpha * (target(i) - w(i));
      const double tol = 1e-12 * (hi - lo);
      if (w(i) <= lo + tol && target(i) < lo)
        w(i) = lo, state[static_cast<size_t>(i)] = at_lo;
      else if (w(i) >= hi - tol && target(i) > hi)
        w(i) = hi, state[static_cast<size_t>(i)] = at_hi;
    }
  }
  return w;
}

Eigen::VectorXd region_weights(const Eigen::MatrixXd& G_in, const Eigen::VectorXd& b, WeightSolve solve, double ridge) {
  const Eigen::MatrixXd G = G_in + ridge * Eigen::MatrixXd::Identity(G_in.rows(), G_in.cols());
  if (solve == WeightSolve::bounded) return solve_box_qp(G, b, 0.0, 1.0);
  return ridged(G).ldlt().solve(b).cwiseMax(0.0).cwiseMin(1.0);
}

Eigen::MatrixXd uncouple_opposed(const Eigen::MatrixXd& G) {
  Eigen::MatrixXd out = G;
  bool changed = false;
  for (Eigen::Index i = 0; i < G.rows(); ++i)
    for (Eigen::Index j = 0; j < G.cols(); ++j)
      if (i != j && out(i, j) < 0) out(i, j) = 0, changed = true;
  if (!changed) return out;
  const double lowest = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(out, Eigen::EigenvaluesOnly).eigenvalues()(0);
  if (lowest < 0) out.diagonal().array() -= lowest;
  return out;
}

double fit_residual(const Eigen::MatrixXd& G, const Eigen::VectorXd& b, double vtv, const Eigen::VectorXd& w) {
  if (!(vtv > 0)) return 0.0;
  const double r = vtv - 2.0 * b.dot(w) + w.dot(G * w);
  return std::max(0.0, r) / vtv;
}

}  // namespace keysmith
