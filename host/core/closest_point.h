// Closest compatible points on a triangle mesh through Embree 3 point queries
// (docs/method.md §1: "closest points with compatible normals ... Embree's point
// queries"). The BVH holds a chosen subset of the mesh's triangles (the
// corresponded pieces of a target); a query returns the closest point on a
// triangle whose normal lies within a given angle of the query's normal, inside
// a search radius, and says whether that point lies on the subset's open
// boundary (a rim, an eye or mouth hole), where a closest point is no match.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

namespace keysmith {

struct ClosestHit {
  int triangle = -1;  // mesh triangle index; -1: nothing compatible within the radius
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d barycentric = Eigen::Vector3d::Zero();  // weights of the triangle's corners F(t, 0..2)
  double distance = 0;
  bool on_boundary = false;  // the point lies on a boundary edge or vertex of the subset
  bool found() const { return triangle >= 0; }
};

class ClosestPointIndex {
 public:
  // `V` #V x 3, `F` #F x 3 (vertices shared between triangles define the
  // boundary: weld seam copies first). `triangles`: the indexed subset, or all
  // when empty. Throws NumericalError when Embree fails (its error callback only
  // records; this constructor throws afterwards).
  ClosestPointIndex(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const std::vector<int>& triangles = {});
  ~ClosestPointIndex();
  ClosestPointIndex(const ClosestPointIndex&) = delete;
  ClosestPointIndex& operator=(const ClosestPointIndex&) = delete;

  // Closest point to `p` within `radius` on an indexed triangle whose unit
  // normal n satisfies n . normal > min_cos (`normal` zero: any triangle).
  ClosestHit closest(const Eigen::Vector3d& p, const Eigen::Vector3d& normal, double radius, double min_cos) const;

  // The same for every row of P (normals N, rows zero for "any"), in parallel.
  std::vector<ClosestHit> closest_rows(const Eigen::MatrixXd& P, const Eigen::MatrixXd& N, double radius,
                                       double min_cos) const;

  // Unit normals of the mesh's triangles (#F x 3, zero for a degenerate one).
  const Eigen::MatrixXd& triangle_normals() const;

  struct Impl;  // the Embree scene and the mesh, in the .cpp

 private:
  std::unique_ptr<Impl> impl_;
};

// Closest point to p on triangle (a, b, c), as barycentric weights of a, b, c
// (Ericson, Real-Time Collision Detection §5.1.5). Exact on edges and corners:
// a weight is exactly 0 there.
Eigen::Vector3d closest_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                    const Eigen::Vector3d& c);

}  // namespace keysmith
