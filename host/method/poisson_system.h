// The Poisson-style normal equations of deformation transfer (docs/method.md §1, §5):
//   A^T A X' = A^T F,
// where row p of A is the gradient operator of target triangle pairs.target[p].
// A^T A depends only on the target's rest shape and the triangle pairs, never
// on the expression: it is factored once (sparse Cholesky, LDL^T) in the
// constructor, and `solve` back-substitutes any number of right-hand sides.
//
// Translation: A has one translation null space per connected piece of the
// target (a head with separate eyes and teeth has many). One vertex per piece
// is held at rest in the factorisation, which picks one minimiser; the caller
// then chooses each piece's translation (see anchor_translation), so results
// never drift from the neutral's place.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCholesky>
#include <vector>

#include "compute/kernels.h"

namespace keysmith {

class PoissonSystem {
 public:
  // `V0` #V x 3 rest positions of the target; `rest` its frames; `pairs` the
  // energy rows. Throws NumericalError when the factorisation fails.
  PoissonSystem(const Eigen::MatrixXd& V0, const RestFrames& rest, const TrianglePairs& pairs);

  // X' (#V x 3) for a right-hand side A^T F (#V x 3). Held vertices stay at rest.
  Eigen::MatrixXd solve(const Eigen::MatrixXd& rhs) const;

  // Relative residual ||A X - F|| / ||F|| of a solution, with F's rows
  // projected on their target triangle's plane (the part the energy can match).
  double relative_residual(const Eigen::MatrixXd& X, const RestFrames& rest, const TrianglePairs& pairs,
                           const Eigen::MatrixXd& gradients) const;

  // Connected piece of every vertex (through the energy's triangles); vertices
  // in no triangle are pieces of their own.
  const Eigen::VectorXi& piece() const { return piece_; }
  int piece_count() const { return piece_count_; }

 private:
  Eigen::MatrixXd V0_;
  Eigen::VectorXi piece_;
  int piece_count_ = 0;
  std::vector<int> free_index_;              // #V: index among the unknowns, or -1 when held at rest
  std::vector<int> held_;                    // held vertices
  Eigen::SparseMatrix<double> K_free_held_;  // coupling of unknowns to held vertices
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt_;
};

// Per-piece translation: shifts each connected piece of X so that the median,
// over the piece's vertices and per axis, of (X - V0) - reference equals zero.
// `reference` is the displacement the result should follow (#V x 3): the
// source's own displacement carried to the target for plain transfer, the
// examples' for retarget. The median makes the still majority of a piece (the
// forehead of a jawOpen) stay put without being pulled by the moving part, and
// reproduces a shape exactly when the gradients do.
void anchor_translation(Eigen::MatrixXd& X, const Eigen::MatrixXd& V0, const Eigen::MatrixXd& reference,
                        const Eigen::VectorXi& piece, int piece_count);

}  // namespace keysmith
