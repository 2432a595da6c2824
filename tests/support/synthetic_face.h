// A face-like test scene generated in code: a domed grid "face", expressions
// made of smooth bumps, and a target of other proportions whose "artist"
// expressions follow a known per-region style. Used by the pipeline tests.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <string>
#include <vector>

#include "host/core/mesh.h"

namespace keysmith::testing {

// An (n x n)-vertex grid over [-1, 1]^2, domed like a face (z up to 0.4),
// triangulated counter-clockwise seen from +z.
inline Mesh dome_grid(int n) {
  Mesh m;
  m.V.resize(n * n, 3);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const double x = -1.0 + 2.0 * i / (n - 1), y = -1.0 + 2.0 * j / (n - 1);
      m.V.row(j * n + i) << x, y, 0.4 * std::exp(-(x * x + y * y));
    }
  m.F.resize(2 * (n - 1) * (n - 1), 3);
  int t = 0;
  for (int j = 0; j + 1 < n; ++j)
    for (int i = 0; i + 1 < n; ++i) {
      const int a = j * n + i, b = a + 1, c = a + n + 1, d = a + n;
      m.F.row(t++) << a, b, c;
      m.F.row(t++) << a, c, d;
    }
  return m;
}

// A smooth bump of displacement `d` centred at (cx, cy) with radius r.
inline Eigen::MatrixXd bump(const Eigen::MatrixXd& V, double cx, double cy, double r, const Eigen::Vector3d& d) {
  Eigen::MatrixXd D(V.rows(), 3);
  for (Eigen::Index v = 0; v < V.rows(); ++v) {
    const double q = (std::pow(V(v, 0) - cx, 2) + std::pow(V(v, 1) - cy, 2)) / (r * r);
    D.row(v) = std::exp(-q) * d.transpose();
  }
  return D;
}

// The target: the source's grid with other proportions (wider, shorter,
// deeper) and a nose-like bump, same topology.
inline Mesh proportioned_target(const Mesh& source) {
  Mesh t = source;
  for (Eigen::Index v = 0; v < t.V.rows(); ++v) {
    const double x = source.V(v, 0), y = source.V(v, 1);
    t.V.row(v) << 1.4 * x, 0.8 * y + 0.05 * x * x, 1.3 * source.V(v, 2) + 0.15 * std::exp(-8 * (x * x + y * y));
  }
  return t;
}

}  // namespace keysmith::testing
