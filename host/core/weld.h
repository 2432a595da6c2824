// Welding of coincident vertices for the solve (docs/method.md,
// "Welding of seams"): game and scan assets duplicate vertices along UV seams, which cuts
// the mesh into pieces that the Poisson solve would let drift apart. Vertices are
// welded when they coincide in the neutral AND in every shape of the set, so a
// seam is closed but a mouth slit whose lips touch at rest and part in jawOpen
// is left open. The file's own vertex order is kept on output.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace keysmith {

struct Weld {
  Eigen::VectorXi to_welded;       // #V(file): welded index of each file vertex
  Eigen::VectorXi representative;  // #V(welded): one file vertex of each welded vertex
  int welded_count() const { return static_cast<int>(representative.size()); }
  int merged_count() const { return static_cast<int>(to_welded.size() - representative.size()); }

  Eigen::MatrixXd to_welded_positions(const Eigen::MatrixXd& X_file) const;
  Eigen::MatrixXd to_file_positions(const Eigen::MatrixXd& X_welded) const;
  Eigen::MatrixXi to_welded_faces(const Eigen::MatrixXi& F_file) const;
};

// Welds vertices of `neutral` that coincide exactly there and within
// `tolerance` (absolute) in every one of `shapes`.
Weld weld_coincident_vertices(const Eigen::MatrixXd& neutral, const std::vector<Eigen::MatrixXd>& shapes,
                              double tolerance);

}  // namespace keysmith
