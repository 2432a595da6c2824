// Per-mesh primitives that several stages share: vertex normals, triangle
// areas and centroids, connected pieces and triangle adjacency. One home for
// each, so that two stages that need "the same" quantity compute it the same
// way, bit for bit.
//   V  #V x 3 double, vertex positions
//   F  #F x 3 int,    triangle vertex indices (mesh.h)
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

namespace keysmith {

// The diagonal of V's bounding box in V's own principal axes (the
// eigenvectors of its vertices' covariance): the length every stage of the
// method measures distances against (search radii, kept-rest distances,
// border widths). Unlike the bounding box in the file's axes it is the same
// for V under any rotation and translation, and scales with V, so a
// character placed otherwise gets the same result in its own frame
// (docs/method.md, "Invariances"). On a character modelled along the file's
// axes the two agree to about 1% (ICT face 26.83 against 27.08).
double principal_diagonal(const Eigen::MatrixXd& V);
// Those axes: the covariance's unit eigenvectors as columns, by increasing
// variance (the identity for fewer than two vertices).
Eigen::Matrix3d principal_axes(const Eigen::MatrixXd& V);

// How vertex_normals treats vertices duplicated at one position (UV seams).
enum class Seams {
  separate,  // each vertex has the normal of its own triangles only
  shared,    // copies at exactly the same position whose own normals agree within 90 degrees share their normal
};

// Area-weighted unit vertex normals of (V, F): #V x 3, zero for a vertex of no
// (or only degenerate) triangles. Seams::shared shades a UV seam smoothly while
// lips that touch at rest (normals facing apart) keep their own normals.
Eigen::MatrixXd vertex_normals(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, Seams seams);

// The groups of two or more vertices at exactly the same position (a seam's
// copies are bit-identical), each in ascending order, the groups in the order
// of their positions: what Seams::shared joins.
std::vector<std::vector<int>> coincident_vertex_groups(const Eigen::MatrixXd& V);

// vertex_normals with Seams::shared's joining over given groups, for many
// shapes of one mesh: the groups are found once on the neutral (whose seams
// every shape keeps), not again per shape. With the groups of V itself the
// result is vertex_normals(V, F, Seams::shared), bit for bit.
Eigen::MatrixXd vertex_normals(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F,
                               const std::vector<std::vector<int>>& seam_groups);

// The same for interleaved rows (x y z per vertex; three indices per
// triangle), written to `normals` (3 x vertex_count values): for a caller
// that runs it for every shape into buffers it keeps (a GLB writer), without
// the allocations (and page faults) of fresh matrices.
void vertex_normals(const double* positions, size_t vertex_count, const int* triangles, size_t triangle_count,
                    const std::vector<std::vector<int>>& seam_groups, double* normals);

// Triangle areas (#F): 0.5 |(b - a) x (c - a)| for corners a, b, c = F(t, 0..2).
Eigen::VectorXd triangle_areas(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F);

// Triangle centroids (#F x 3): (a + b + c) / 3, summed in that order.
Eigen::MatrixXd triangle_centroids(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F);

// Union-find over the elements 0..n-1 with path halving. join keeps the
// smaller root, so the root of every set is its smallest element.
class DisjointSets {
 public:
  explicit DisjointSets(int n);
  int find(int v);
  void join(int a, int b);

 private:
  std::vector<int> parent_;
};

struct ConnectedPieces {
  Eigen::VectorXi piece;  // #V: piece of each vertex, numbered 0..count-1 in order of each piece's lowest vertex
  int count = 0;
};

// The pieces of vertices 0..vertex_count-1 connected through the triangles F;
// a vertex of no triangle is a piece of its own.
ConnectedPieces connected_pieces(const Eigen::MatrixXi& F, int vertex_count);

// A key of the undirected edge (a, b), the same for (b, a): for hashing edges.
inline uint64_t undirected_edge_key(int a, int b) {
  return (static_cast<uint64_t>(a < b ? a : b) << 32) | static_cast<uint32_t>(a < b ? b : a);
}

// Vertices (#V = vertex_count, 1: on) of an edge that only one triangle of F
// uses: the open boundary (a rim, an eye or mouth hole).
std::vector<uint8_t> boundary_vertices(const Eigen::MatrixXi& F, int vertex_count);

// Pairs (s, t), s < t, of triangles that share an edge: one pair per shared
// edge, so two triangles that share two edges give two pairs, and an edge of k
// triangles gives every one of its k(k-1)/2 pairs. Ordered by t, then by t's
// edge (corner c to c+1), then by s. `include` (#F, nonzero: included), when
// not empty, limits the pairs to the included triangles.
std::vector<std::array<int, 2>> adjacent_triangle_pairs(const Eigen::MatrixXi& F,
                                                        const std::vector<uint8_t>& include = {});

// adjacent_triangle_pairs as lists (#F): the triangles across each triangle's
// edges, a neighbour listed once per edge it shares.
std::vector<std::vector<int>> triangle_adjacency(const Eigen::MatrixXi& F);

}  // namespace keysmith
