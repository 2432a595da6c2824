// Rest-pose preparation shared by both backends: frames of the rest triangles
// and the vertex tables of the energy rows. Computed once per mesh on the host.
#include <algorithm>

#include "compute/kernels.h"
#include "compute/math/triangle_math.h"

namespace keysmith {

RestFrames compute_rest_frames(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F) {
  RestFrames rest;
  rest.F = F;
  const Eigen::Index m = F.rows();
  rest.Vinv.setZero(m, 9);
  rest.normal.setZero(m, 3);
  rest.valid.assign(static_cast<size_t>(m), 0);
  for (Eigen::Index i = 0; i < m; ++i) {
    bool degenerate = false;
    const tri::Mat3 frame = tri::triangle_frame(V.row(F(i, 0)).transpose(), V.row(F(i, 1)).transpose(),
                                                V.row(F(i, 2)).transpose(), &degenerate);
    if (degenerate || !frame.allFinite()) {
      ++rest.degenerate_count;
      continue;
    }
    rest.valid[static_cast<size_t>(i)] = 1;
    tri::pack(frame.inverse(), rest.Vinv.row(i));
    rest.normal.row(i) = frame.col(2).normalized().transpose();
  }
  return rest;
}

void index_pair_vertices(TrianglePairs& pairs, const Eigen::MatrixXi& target_F, int vertex_count) {
  const int rows = pairs.rows();
  pairs.vertex_rows_offset.assign(static_cast<size_t>(vertex_count) + 1, 0);
  for (int p = 0; p < rows; ++p)
    for (int c = 0; c < 3; ++c) ++pairs.vertex_rows_offset[static_cast<size_t>(target_F(pairs.target[p], c)) + 1];
  for (int v = 0; v < vertex_count; ++v) pairs.vertex_rows_offset[v + 1] += pairs.vertex_rows_offset[v];
  pairs.vertex_rows_row.assign(static_cast<size_t>(pairs.vertex_rows_offset.back()), 0);
  pairs.vertex_rows_corner.assign(pairs.vertex_rows_row.size(), 0);
  std::vector<int> fill(pairs.vertex_rows_offset.begin(), pairs.vertex_rows_offset.end() - 1);
  for (int p = 0; p < rows; ++p)
    for (int c = 0; c < 3; ++c) {
      const int at = fill[static_cast<size_t>(target_F(pairs.target[p], c))]++;
      pairs.vertex_rows_row[static_cast<size_t>(at)] = p;
      pairs.vertex_rows_corner[static_cast<size_t>(at)] = static_cast<uint8_t>(c);
    }
}

TrianglePairs identity_pairs(const RestFrames& target, int vertex_count) {
  const auto valid = static_cast<int>(std::count(target.valid.begin(), target.valid.end(), 1));
  TrianglePairs pairs;
  pairs.source.resize(valid);
  pairs.target.resize(valid);
  int p = 0;
  for (int i = 0; i < static_cast<int>(target.valid.size()); ++i)
    if (target.valid[static_cast<size_t>(i)]) pairs.source[p] = pairs.target[p] = i, ++p;
  index_pair_vertices(pairs, target.F, vertex_count);
  return pairs;
}

}  // namespace keysmith
