// The target's mirror map: each vertex to the point of the surface that is its
// mirror image across the face's plane of symmetry (docs/method.md,
// "Mirrored examples"). It turns a one-sided example (eyeBlinkLeft) into an example for the
// opposite side's expression (eyeBlinkRight).
//
// The plane is found from the geometry: starting from each of the mesh's
// principal axes and the coordinate axes, an iteration reflects the vertices,
// finds the closest surface points with compatible (reflected) normals, and
// refits the plane to those pairs; the start with the smallest median residual
// wins.
// The mirror image of a vertex is a point on a triangle (barycentric), so the
// two halves need not share a vertex layout.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace keysmith {

struct MirrorMap {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitX();  // unit normal of the plane n . x = offset
  double offset = 0;
  // Per vertex: the triangle holding its mirror image and the image's
  // barycentric weights of that triangle's corners F(t, 0..2).
  std::vector<int> triangle;
  Eigen::MatrixXd barycentric;  // #V x 3
  // Distance from each reflected vertex to the surface, as a fraction of the
  // bounding-box diagonal: zero on an exactly symmetric mesh.
  Eigen::VectorXd residual;
  double residual_mean = 0, residual_p95 = 0, residual_max = 0;

  // The reflection across the plane's direction, I - 2 n n^T.
  Eigen::Matrix3d reflection() const;
  // A displacement field (#V x 3) moved to the other side: row v becomes the
  // reflection of the field at v's mirror image. Mirroring eyeBlinkLeft's
  // displacement gives eyeBlinkRight's.
  Eigen::MatrixXd mirror_displacement(const Eigen::MatrixXd& D, const Eigen::MatrixXi& F) const;
};

// Finds the plane of symmetry of (V, F) and the mirror map. Throws
// NumericalError on an empty mesh or when the closest-point index fails.
MirrorMap find_mirror_map(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F);

}  // namespace keysmith
