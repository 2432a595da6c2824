#include "host/core/mesh_ops.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <map>
#include <numeric>
#include <unordered_map>

namespace keysmith {

Eigen::MatrixXd vertex_normals(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, Seams seams) {
  Eigen::MatrixXd N = Eigen::MatrixXd::Zero(V.rows(), 3);
  for (Eigen::Index t = 0; t < F.rows(); ++t) {
    const Eigen::Vector3d a = V.row(F(t, 0)), b = V.row(F(t, 1)), c = V.row(F(t, 2));
    const Eigen::RowVector3d n = (b - a).cross(c - a).transpose();  // length = twice the area: area weighting
    for (int k = 0; k < 3; ++k) N.row(F(t, k)) += n;
  }
  if (seams == Seams::shared) {
    // Exact equality of positions, since a seam's copies are bit-identical.
    std::map<std::array<double, 3>, std::vector<Eigen::Index>> at;
    for (Eigen::Index v = 0; v < V.rows(); ++v) at[{V(v, 0), V(v, 1), V(v, 2)}].push_back(v);
    const Eigen::MatrixXd own = N;
    for (const auto& [position, group] : at) {
      if (group.size() < 2) continue;
      for (Eigen::Index v : group)
        for (Eigen::Index w : group)
          if (w != v && own.row(v).dot(own.row(w)) > 0) N.row(v) += own.row(w);
    }
  }
  for (Eigen::Index v = 0; v < N.rows(); ++v) {
    const double len = N.row(v).norm();
    if (len > 0) N.row(v) /= len;
  }
  return N;
}

Eigen::VectorXd triangle_areas(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F) {
  Eigen::VectorXd area(F.rows());
  for (Eigen::Index t = 0; t < F.rows(); ++t) {
    const Eigen::Vector3d a = V.row(F(t, 0)), b = V.row(F(t, 1)), c = V.row(F(t, 2));
    area(t) = 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

Eigen::MatrixXd triangle_centroids(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F) {
  Eigen::MatrixXd C(F.rows(), 3);
  for (Eigen::Index t = 0; t < F.rows(); ++t) C.row(t) = (V.row(F(t, 0)) + V.row(F(t, 1)) + V.row(F(t, 2))) / 3.0;
  return C;
}

DisjointSets::DisjointSets(int n) : parent_(static_cast<size_t>(n)) { std::iota(parent_.begin(), parent_.end(), 0); }

int DisjointSets::find(int v) {
  while (parent_[static_cast<size_t>(v)] != v)
    v = parent_[static_cast<size_t>(v)] = parent_[static_cast<size_t>(parent_[static_cast<size_t>(v)])];
  return v;
}

void DisjointSets::join(int a, int b) {
  a = find(a), b = find(b);
  if (a != b) parent_[static_cast<size_t>(std::max(a, b))] = std::min(a, b);
}

ConnectedPieces connected_pieces(const Eigen::MatrixXi& F, int vertex_count) {
  DisjointSets sets(vertex_count);
  for (Eigen::Index t = 0; t < F.rows(); ++t) {
    sets.join(F(t, 0), F(t, 1));
    sets.join(F(t, 0), F(t, 2));
  }
  ConnectedPieces out;
  out.piece.resize(vertex_count);
  std::vector<int> of_root(static_cast<size_t>(vertex_count), -1);
  for (int v = 0; v < vertex_count; ++v) {
    int& p = of_root[static_cast<size_t>(sets.find(v))];
    if (p < 0) p = out.count++;
    out.piece(v) = p;
  }
  return out;
}

std::vector<uint8_t> boundary_vertices(const Eigen::MatrixXi& F, int vertex_count) {
  std::unordered_map<uint64_t, int> uses;
  for (Eigen::Index t = 0; t < F.rows(); ++t)
    for (int c = 0; c < 3; ++c) ++uses[undirected_edge_key(F(t, c), F(t, (c + 1) % 3))];
  std::vector<uint8_t> out(static_cast<size_t>(vertex_count), 0);
  for (const auto& [key, count] : uses)
    if (count == 1) out[key >> 32] = out[key & 0xffffffffu] = 1;
  return out;
}

std::vector<std::array<int, 2>> adjacent_triangle_pairs(const Eigen::MatrixXi& F, const std::vector<uint8_t>& include) {
  // Undirected edge -> the triangles met on it so far, in the order met.
  std::unordered_map<uint64_t, std::vector<int>> on_edge;
  on_edge.reserve(static_cast<size_t>(F.rows()) * 2);
  std::vector<std::array<int, 2>> pairs;
  for (int t = 0; t < F.rows(); ++t) {
    if (!include.empty() && !include[static_cast<size_t>(t)]) continue;
    for (int c = 0; c < 3; ++c) {
      std::vector<int>& met = on_edge[undirected_edge_key(F(t, c), F(t, (c + 1) % 3))];
      for (int s : met)
        if (s != t) pairs.push_back({s, t});
      met.push_back(t);
    }
  }
  return pairs;
}

std::vector<std::vector<int>> triangle_adjacency(const Eigen::MatrixXi& F) {
  std::vector<std::vector<int>> adjacent(static_cast<size_t>(F.rows()));
  for (const auto& [s, t] : adjacent_triangle_pairs(F)) {
    adjacent[static_cast<size_t>(s)].push_back(t);
    adjacent[static_cast<size_t>(t)].push_back(s);
  }
  return adjacent;
}

}  // namespace keysmith
