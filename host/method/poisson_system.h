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
#include <future>
#include <vector>

#include "compute/kernels.h"

namespace keysmith {

class PoissonSystem {
 public:
  // `V0` #V x 3 rest positions of the target; `rest` its frames; `pairs` the
  // energy rows. Assembles the system and starts factoring it on a thread of
  // its own; wait() (or the first solve) waits for it and throws
  // NumericalError when the factorisation failed.
  PoissonSystem(const Eigen::MatrixXd& V0, const RestFrames& rest, const TrianglePairs& pairs);
  ~PoissonSystem();
  PoissonSystem(const PoissonSystem&) = delete;
  PoissonSystem& operator=(const PoissonSystem&) = delete;

  void wait() const;

  // Systems factored by this process so far (a batch of jobs reports how
  // many it needed: one per target that jobs share).
  static int factorisations();

  // X' (#V x 3) for a right-hand side A^T F (#V x 3). Held vertices stay at rest.
  Eigen::MatrixXd solve(const Eigen::MatrixXd& rhs) const;

  // The same system in displacement form, for many shapes at once: each
  // rhs[k] = A^T (F - I) (#V x 3) is replaced by its displacement D with
  // A^T A D = rhs on the unknowns and D = 0 on held vertices (so X' = V0 + D
  // is solve(A^T F)). The shapes' columns go through the factor together, a
  // few shapes at a time, which reads the factor once per group instead of
  // once per column: about 3x less time per shape than solve() on a full head
  // (BENCHMARKS.md). Results do not depend on how many shapes are passed.
  // Safe to call from several threads at once.
  void solve_displacements(std::vector<Eigen::MatrixXd>& rhs) const;

  // Connected piece of every vertex (through the energy's triangles); vertices
  // in no triangle are pieces of their own.
  const Eigen::VectorXi& piece() const { return piece_; }
  int piece_count() const { return piece_count_; }
  // The vertices of piece q, in increasing order: piece_vertex[piece_start[q]
  // .. piece_start[q + 1] - 1].
  const std::vector<int>& piece_start() const { return piece_start_; }
  const std::vector<int>& piece_vertex() const { return piece_vertex_; }
  // The principal axes of the rest positions (columns): the axes the anchor
  // takes its medians along, which turn with the character.
  const Eigen::Matrix3d& principal_axes() const { return axes_; }

 private:
  void factor(const Eigen::SparseMatrix<double>& K, int unknowns);

  Eigen::MatrixXd V0_;
  Eigen::Matrix3d axes_ = Eigen::Matrix3d::Identity();
  Eigen::VectorXi piece_;
  int piece_count_ = 0;
  std::vector<int> piece_start_, piece_vertex_;
  std::vector<int> free_index_;              // #V: index among the unknowns, or -1 when held at rest
  std::vector<int> held_;                    // held vertices
  std::vector<int> free_vertex_;             // the vertex of each unknown
  Eigen::SparseMatrix<double> K_free_held_;  // coupling of unknowns to held vertices
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt_;
  // The factor P^T L D L^T P of ldlt_, copied for solve_displacements: L's
  // strictly lower part by columns (unit diagonal implied), D, and the
  // permutation as `order[i]`: the unknown that row i of L belongs to.
  std::vector<int> L_start_, L_row_;
  std::vector<double> L_value_, D_inverse_;
  std::vector<int> order_;
  std::shared_future<void> factored_;
};

// Per-piece translation in displacement form: shifts each connected piece of
// the displacement D (#V x 3) so that the median, over the piece's vertices
// and along each of the rest mesh's principal axes, of reference - D equals
// zero. The principal axes, not the file's, so that a turned character gets
// the same shift turned (docs/method.md, "Invariances"). `reference` is the displacement
// the result should follow: the source's own displacement carried to the
// target for plain transfer, the examples' for retarget. The median makes the
// still majority of a piece (the forehead of a jawOpen) stay put without being
// pulled by the moving part, and reproduces a shape exactly when the gradients
// do. `scratch` is reused between calls to avoid allocation.
void anchor_displacement(Eigen::MatrixXd& D, const Eigen::MatrixXd& reference, const PoissonSystem& system,
                         std::vector<double>& scratch);

}  // namespace keysmith
