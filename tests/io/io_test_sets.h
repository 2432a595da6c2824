// Small blendshape sets built in code, shared by the I/O tests.
#pragma once

#include <cmath>

#include "host/core/mesh.h"

namespace keysmith::testing {

// nx x ny grid in the z = 0 plane (z varies a little), two triangles per cell.
inline Mesh grid(int nx, int ny, double spacing) {
  Mesh mesh;
  mesh.V.resize(nx * ny, 3);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) mesh.V.row(j * nx + i) << 0.0123 + i * spacing, -0.45 + j * spacing, 0.01 * (i % 3);
  mesh.F.resize(2 * (nx - 1) * (ny - 1), 3);
  int f = 0;
  for (int j = 0; j + 1 < ny; ++j)
    for (int i = 0; i + 1 < nx; ++i) {
      const int a = j * nx + i, b = a + 1, c = a + nx + 1, d = a + nx;
      mesh.F.row(f++) << a, b, c;
      mesh.F.row(f++) << a, c, d;
    }
  return mesh;
}

// Three shapes on a 10 x 10 grid: a few moved vertices (stored sparse), every
// vertex moved (stored dense) and no motion at all (stored sparse with one
// explicit zero).
inline BlendshapeSet small_set() {
  BlendshapeSet set;
  set.neutral = grid(10, 10, 0.1);
  const Eigen::Index n = set.neutral.V.rows();
  Eigen::MatrixXd few = set.neutral.V;
  few.row(3) += Eigen::RowVector3d(0.0, 0.0, 0.25);
  few.row(57) += Eigen::RowVector3d(-0.1, 0.05, 0.0);
  few.row(99) += Eigen::RowVector3d(0.0, 1e-3, 0.0);
  Eigen::MatrixXd all = set.neutral.V;
  for (Eigen::Index i = 0; i < n; ++i)
    all.row(i) += Eigen::RowVector3d(0.01 * static_cast<double>(i), -0.02, 0.003 * std::sin(static_cast<double>(i)));
  set.names = {"fewMoved", "allMoved", "still"};
  set.shapes = {few, all, set.neutral.V};
  return set;
}

}  // namespace keysmith::testing
