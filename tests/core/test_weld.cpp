// Welding coincident vertices (host/core/weld.h): seam copies merge, lips that
// touch at rest and part in a shape do not, and positions round-trip.
#include <gtest/gtest.h>

#include "host/core/weld.h"

namespace ks = keysmith;

namespace {

// Two triangles of a square cut along its diagonal (0, 2), the diagonal's
// vertices duplicated (a UV seam): 4 is a copy of 0, 5 of 2.
struct CutSquare {
  Eigen::MatrixXd V{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 0}, {1, 1, 0}};
  Eigen::MatrixXi F{{0, 1, 2}, {4, 5, 3}};
};

}  // namespace

TEST(Weld, SeamCopiesMergeAndPositionsRoundTrip) {
  const CutSquare m;
  const ks::Weld weld = ks::weld_coincident_vertices(m.V, {}, 0.0);
  EXPECT_EQ(weld.welded_count(), 4);
  EXPECT_EQ(weld.merged_count(), 2);
  EXPECT_EQ(weld.to_welded(4), weld.to_welded(0));
  EXPECT_EQ(weld.to_welded(5), weld.to_welded(2));
  EXPECT_NE(weld.to_welded(1), weld.to_welded(3));
  // The file's order is kept: the first vertex of each position represents it.
  for (int w = 0; w < weld.welded_count(); ++w) EXPECT_EQ(weld.to_welded(weld.representative(w)), w);
  EXPECT_EQ(weld.representative(weld.to_welded(4)), 0);

  // Positions survive welded -> file exactly, copies included.
  const Eigen::MatrixXd welded = weld.to_welded_positions(m.V);
  ASSERT_EQ(welded.rows(), 4);
  EXPECT_EQ(weld.to_file_positions(welded), m.V);
  // The welded triangles share the diagonal: both name the same two vertices.
  const Eigen::MatrixXi F = weld.to_welded_faces(m.F);
  EXPECT_EQ(F(1, 0), F(0, 0));
  EXPECT_EQ(F(1, 1), F(0, 2));
  // A shape moving copies alike still welds them.
  Eigen::MatrixXd shape = m.V;
  shape.col(2).setConstant(0.25);
  EXPECT_EQ(ks::weld_coincident_vertices(m.V, {shape}, 0.0).welded_count(), 4);
}

TEST(Weld, VerticesApartInOneShapeAreNotWelded) {
  // Vertices 0 and 4 coincide in the neutral (lips touching at rest) but part
  // in the second shape (jawOpen); 2 and 5 stay together in both.
  const CutSquare m;
  Eigen::MatrixXd still = m.V, open = m.V;
  open(4, 1) -= 0.1;
  const ks::Weld weld = ks::weld_coincident_vertices(m.V, {still, open}, 1e-6);
  EXPECT_EQ(weld.welded_count(), 5);
  EXPECT_NE(weld.to_welded(4), weld.to_welded(0));
  EXPECT_EQ(weld.to_welded(5), weld.to_welded(2));
  // Within the tolerance they weld; beyond it they do not.
  Eigen::MatrixXd near = m.V;
  near(4, 1) -= 0.5e-6;
  EXPECT_EQ(ks::weld_coincident_vertices(m.V, {near}, 1e-6).welded_count(), 4);
  EXPECT_EQ(ks::weld_coincident_vertices(m.V, {near}, 1e-7).welded_count(), 5);
  // Round trip of the parted shape keeps each vertex's own position.
  EXPECT_EQ(weld.to_file_positions(weld.to_welded_positions(open)), open);
}

TEST(Weld, PositionsApartInTheNeutralNeverWeld) {
  // 1e-12 apart in the neutral: the neutral must coincide exactly, whatever
  // the shape tolerance.
  CutSquare m;
  m.V(4, 0) = 1e-12;
  EXPECT_EQ(ks::weld_coincident_vertices(m.V, {}, 1.0).welded_count(), 5);
}
