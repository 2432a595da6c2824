// The data model: plain Eigen matrices, as in libigl.
//   V  #V x 3 double, vertex positions
//   F  #F x 3 int,    triangle vertex indices, counter-clockwise seen from outside
// A blendshape set is a neutral mesh plus named expressions, each stored as
// absolute positions (#V x 3) in the neutral's vertex order.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace keysmith {

struct Mesh {
  Eigen::MatrixXd V;  // #V x 3
  Eigen::MatrixXi F;  // #F x 3
};

struct BlendshapeSet {
  Mesh neutral;
  std::vector<std::string> names;       // one per shape, unique
  std::vector<Eigen::MatrixXd> shapes;  // absolute positions, each #V x 3

  int vertex_count() const { return static_cast<int>(neutral.V.rows()); }
  int triangle_count() const { return static_cast<int>(neutral.F.rows()); }
  int shape_count() const { return static_cast<int>(shapes.size()); }
  // Index of the shape called `name`, or -1.
  int find(const std::string& name) const {
    for (size_t k = 0; k < names.size(); ++k)
      if (names[k] == name) return static_cast<int>(k);
    return -1;
  }
};

// Axis-aligned bounding box diagonal length of V (0 for an empty mesh).
inline double bounding_box_diagonal(const Eigen::MatrixXd& V) {
  if (V.rows() == 0) return 0.0;
  return (V.colwise().maxCoeff() - V.colwise().minCoeff()).norm();
}

}  // namespace keysmith
