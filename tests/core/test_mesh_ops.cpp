// The shared mesh primitives (host/core/mesh_ops.h) on meshes small enough to
// know every answer by hand.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "host/core/mesh_ops.h"

namespace ks = keysmith;

namespace {

// Exact in binary or a few roundings from it: areas, centroids and normals of
// the hand-made meshes below are known to this.
constexpr double kTol = 1e-12;

// The unit square in z = 0 split along its diagonal (0, 2) into two triangles.
struct Quad {
  Eigen::MatrixXd V{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  Eigen::MatrixXi F{{0, 1, 2}, {0, 2, 3}};
};

// A roof: two planes meeting along a ridge over the y axis (x = 0, z = 0.5),
// falling to z = 0 at x = -1 and x = +1, so their normals (-0.5, 0, 1) and
// (0.5, 0, 1) agree within 90 degrees. The ridge vertices are duplicated, a UV
// seam: 0, 1 for the left plane, 4, 5 for the right one.
struct Roof {
  Eigen::MatrixXd V{{0, 0, 0.5}, {0, 1, 0.5}, {-1, 1, 0}, {-1, 0, 0},  // left plane: ridge copies 0, 1
                    {0, 0, 0.5}, {0, 1, 0.5}, {1, 1, 0},  {1, 0, 0}};  // right plane: ridge copies 4, 5
  Eigen::MatrixXi F{{0, 1, 2}, {0, 2, 3}, {4, 7, 6}, {4, 6, 5}};       // counter-clockwise seen from above
};

}  // namespace

TEST(MeshOps, TriangleAreasAndCentroidsOfAKnownTriangle) {
  // Legs 3 and 4 along x and y, lifted to z = 2: area 6, centroid (1, 4/3, 2).
  const Eigen::MatrixXd V{{0, 0, 2}, {3, 0, 2}, {0, 4, 2}};
  const Eigen::MatrixXi F{{0, 1, 2}};
  const Eigen::VectorXd area = ks::triangle_areas(V, F);
  const Eigen::MatrixXd centroid = ks::triangle_centroids(V, F);
  ASSERT_EQ(area.size(), 1);
  ASSERT_EQ(centroid.rows(), 1);
  EXPECT_NEAR(area(0), 6.0, kTol);
  EXPECT_NEAR((centroid.row(0) - Eigen::RowVector3d(1, 4.0 / 3.0, 2)).norm(), 0, kTol);
  // The area does not depend on which corner comes first or on orientation.
  const Eigen::MatrixXi G{{1, 2, 0}, {0, 2, 1}};
  const Eigen::VectorXd area_g = ks::triangle_areas(V, G);
  EXPECT_NEAR(area_g(0), 6.0, kTol);
  EXPECT_NEAR(area_g(1), 6.0, kTol);
}

TEST(MeshOps, AreasOfATriangulatedSquareSumToItsArea) {
  const Quad q;
  EXPECT_NEAR(ks::triangle_areas(q.V, q.F).sum(), 1.0, kTol);
}

TEST(MeshOps, PiecesOfTwoSeparateTrianglesAreTwo) {
  const Eigen::MatrixXi F{{0, 1, 2}, {3, 4, 5}};
  const ks::ConnectedPieces pieces = ks::connected_pieces(F, 7);  // vertex 6 is in no triangle
  EXPECT_EQ(pieces.count, 3);
  ASSERT_EQ(pieces.piece.size(), 7);
  // Numbered in order of each piece's lowest vertex.
  for (int v = 0; v < 3; ++v) EXPECT_EQ(pieces.piece(v), 0);
  for (int v = 3; v < 6; ++v) EXPECT_EQ(pieces.piece(v), 1);
  EXPECT_EQ(pieces.piece(6), 2);
  // Joined through a shared vertex, they are one.
  const Eigen::MatrixXi G{{0, 1, 2}, {2, 3, 4}};
  EXPECT_EQ(ks::connected_pieces(G, 5).count, 1);
}

TEST(MeshOps, DisjointSetsKeepTheSmallestElementAsRoot) {
  ks::DisjointSets sets(6);
  sets.join(4, 5);
  sets.join(5, 2);
  sets.join(3, 1);
  EXPECT_EQ(sets.find(4), 2);
  EXPECT_EQ(sets.find(5), 2);
  EXPECT_EQ(sets.find(3), 1);
  EXPECT_EQ(sets.find(0), 0);
  sets.join(3, 4);
  for (int v : {1, 2, 3, 4, 5}) EXPECT_EQ(sets.find(v), 1);
}

TEST(MeshOps, AdjacencyOfAQuadSplitInTwoTriangles) {
  const Quad q;
  const auto pairs = ks::adjacent_triangle_pairs(q.F);
  ASSERT_EQ(pairs.size(), 1u);  // only the diagonal is shared
  EXPECT_EQ(pairs[0], (std::array<int, 2>{0, 1}));
  const auto adjacent = ks::triangle_adjacency(q.F);
  ASSERT_EQ(adjacent.size(), 2u);
  EXPECT_EQ(adjacent[0], std::vector<int>{1});
  EXPECT_EQ(adjacent[1], std::vector<int>{0});
  // A triangle left out has no neighbours.
  EXPECT_TRUE(ks::adjacent_triangle_pairs(q.F, {1, 0}).empty());
}

TEST(MeshOps, AdjacencyOfAnEdgeOfThreeTrianglesPairsThemAll) {
  // Three fins on the edge (0, 1): every two of them are adjacent.
  const Eigen::MatrixXi F{{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  const auto pairs = ks::adjacent_triangle_pairs(F);
  const std::vector<std::array<int, 2>> expected = {{0, 1}, {0, 2}, {1, 2}};
  EXPECT_EQ(pairs, expected);
  for (const auto& list : ks::triangle_adjacency(F)) EXPECT_EQ(list.size(), 2u);
}

TEST(MeshOps, BoundaryOfAQuadIsItsRimAndAClosedMeshHasNone) {
  const Quad q;
  EXPECT_EQ(ks::boundary_vertices(q.F, 5), (std::vector<uint8_t>{1, 1, 1, 1, 0}));
  const Eigen::MatrixXi tetrahedron{{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {0, 3, 2}};
  EXPECT_EQ(ks::boundary_vertices(tetrahedron, 4), (std::vector<uint8_t>(4, 0)));
}

TEST(MeshOps, VertexNormalsOfAFlatSquareAreItsNormal) {
  const Quad q;
  for (const ks::Seams seams : {ks::Seams::separate, ks::Seams::shared}) {
    const Eigen::MatrixXd N = ks::vertex_normals(q.V, q.F, seams);
    for (Eigen::Index v = 0; v < 4; ++v) EXPECT_NEAR((N.row(v) - Eigen::RowVector3d(0, 0, 1)).norm(), 0, kTol);
  }
}

TEST(MeshOps, SeamAwareNormalsAgreeAcrossADuplicatedVertex) {
  const Roof r;
  const double s = 1 / std::sqrt(1.25);
  const Eigen::RowVector3d left(-0.5 * s, 0, s), right(0.5 * s, 0, s), up(0, 0, 1);
  // Separate: each ridge copy has its own plane's normal.
  const Eigen::MatrixXd N = ks::vertex_normals(r.V, r.F, ks::Seams::separate);
  for (Eigen::Index v : {0, 1}) EXPECT_NEAR((N.row(v) - left).norm(), 0, kTol) << v;
  for (Eigen::Index v : {4, 5}) EXPECT_NEAR((N.row(v) - right).norm(), 0, kTol) << v;
  // Shared: both copies of a ridge vertex get the normal of the welded roof,
  // straight up (the two planes weigh the same), and agree exactly.
  const Eigen::MatrixXd S = ks::vertex_normals(r.V, r.F, ks::Seams::shared);
  for (Eigen::Index v : {0, 1, 4, 5}) EXPECT_NEAR((S.row(v) - up).norm(), 0, kTol) << v;
  EXPECT_EQ(S.row(0), S.row(4));
  EXPECT_EQ(S.row(1), S.row(5));
  // Away from the seam nothing changes.
  for (Eigen::Index v : {2, 3, 6, 7}) EXPECT_EQ(S.row(v), N.row(v)) << v;

  // The seam found once and given (as for many shapes of one mesh): the
  // same normals, bit for bit; after the roof folds, its copies still join.
  const std::vector<std::vector<int>> groups = ks::coincident_vertex_groups(r.V);
  EXPECT_EQ(groups, (std::vector<std::vector<int>>{{0, 4}, {1, 5}}));
  EXPECT_EQ(ks::vertex_normals(r.V, r.F, groups), S);
  Eigen::MatrixXd folded = r.V;
  folded.col(2) *= 1.5;
  const Eigen::MatrixXd F2 = ks::vertex_normals(folded, r.F, groups);
  EXPECT_EQ(F2, ks::vertex_normals(folded, r.F, ks::Seams::shared));
  EXPECT_NEAR((F2.row(0) - up).norm(), 0, kTol);
}

TEST(MeshOps, SeamAwareNormalsKeepTouchingLipsApart) {
  // Two squares meeting along y = 0, each with its own copies of the shared
  // vertices, oriented oppositely: normals facing apart, as lips that touch at
  // rest. The copies do not share their normals.
  const Eigen::MatrixXd V{{0, 0, 0}, {1, 0, 0}, {1, 1, 0},  {0, 1, 0},    // upper lip, normal +z
                          {0, 0, 0}, {1, 0, 0}, {1, -1, 0}, {0, -1, 0}};  // lower lip, normal -z
  const Eigen::MatrixXi F{{0, 1, 2}, {0, 2, 3}, {4, 5, 6}, {4, 6, 7}};
  const Eigen::MatrixXd S = ks::vertex_normals(V, F, ks::Seams::shared);
  for (Eigen::Index v : {0, 1}) EXPECT_NEAR((S.row(v) - Eigen::RowVector3d(0, 0, 1)).norm(), 0, kTol) << v;
  for (Eigen::Index v : {4, 5}) EXPECT_NEAR((S.row(v) - Eigen::RowVector3d(0, 0, -1)).norm(), 0, kTol) << v;
}

TEST(MeshOps, VertexNormalOfAnIsolatedVertexIsZero) {
  const Quad q;
  Eigen::MatrixXd V(5, 3);
  V << q.V, Eigen::RowVector3d(5, 5, 5);
  for (const ks::Seams seams : {ks::Seams::separate, ks::Seams::shared}) {
    const Eigen::MatrixXd N = ks::vertex_normals(V, q.F, seams);
    EXPECT_EQ(N.row(4).norm(), 0.0);
  }
}
