#include "host/core/mesh_ops.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <unordered_map>

namespace keysmith {

Eigen::Matrix3d principal_axes(const Eigen::MatrixXd& V) {
  if (V.rows() < 2) return Eigen::Matrix3d::Identity();
  const Eigen::MatrixXd centred = V.rowwise() - V.colwise().mean();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> axes(centred.transpose() * centred);
  return axes.eigenvectors();
}

double principal_diagonal(const Eigen::MatrixXd& V) {
  if (V.rows() == 0) return 0.0;
  const Eigen::MatrixXd along = V * principal_axes(V);
  return (along.colwise().maxCoeff() - along.colwise().minCoeff()).norm();
}

Eigen::MatrixXd vertex_normals(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, Seams seams) {
  if (seams == Seams::shared) return vertex_normals(V, F, coincident_vertex_groups(V));
  return vertex_normals(V, F, std::vector<std::vector<int>>{});
}

std::vector<std::vector<int>> coincident_vertex_groups(const Eigen::MatrixXd& V) {
  // Exact equality of positions, since a seam's copies are bit-identical.
  std::map<std::array<double, 3>, std::vector<int>> at;
  for (Eigen::Index v = 0; v < V.rows(); ++v) at[{V(v, 0), V(v, 1), V(v, 2)}].push_back(static_cast<int>(v));
  std::vector<std::vector<int>> groups;
  for (auto& [position, group] : at)
    if (group.size() > 1) groups.push_back(std::move(group));
  return groups;
}

Eigen::MatrixXd vertex_normals(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F,
                               const std::vector<std::vector<int>>& seam_groups) {
  const auto n = static_cast<size_t>(V.rows());
  std::vector<double> p(3 * n), normals(3 * n);
  std::vector<int> triangles(3 * static_cast<size_t>(F.rows()));
  for (size_t v = 0; v < n; ++v)
    for (size_t c = 0; c < 3; ++c) p[3 * v + c] = V(static_cast<Eigen::Index>(v), static_cast<Eigen::Index>(c));
  for (Eigen::Index t = 0; t < F.rows(); ++t)
    for (Eigen::Index c = 0; c < 3; ++c) triangles[static_cast<size_t>(3 * t + c)] = F(t, c);
  vertex_normals(p.data(), n, triangles.data(), static_cast<size_t>(F.rows()), seam_groups, normals.data());
  Eigen::MatrixXd N(V.rows(), 3);
  for (size_t v = 0; v < n; ++v)
    for (size_t c = 0; c < 3; ++c) N(static_cast<Eigen::Index>(v), static_cast<Eigen::Index>(c)) = normals[3 * v + c];
  return N;
}

void vertex_normals(const double* p, size_t vertex_count, const int* triangles, size_t triangle_count,
                    const std::vector<std::vector<int>>& seam_groups, double* sum) {
  std::fill(sum, sum + 3 * vertex_count, 0.0);
  for (size_t t = 0; t < triangle_count; ++t) {
    const size_t ia = 3 * static_cast<size_t>(triangles[3 * t]), ib = 3 * static_cast<size_t>(triangles[3 * t + 1]),
                 ic = 3 * static_cast<size_t>(triangles[3 * t + 2]);
    const double e0 = p[ib] - p[ia], e1 = p[ib + 1] - p[ia + 1], e2 = p[ib + 2] - p[ia + 2];
    const double f0 = p[ic] - p[ia], f1 = p[ic + 1] - p[ia + 1], f2 = p[ic + 2] - p[ia + 2];
    // (b - a) x (c - a): its length is twice the area, the area weighting.
    const double n0 = e1 * f2 - e2 * f1, n1 = e2 * f0 - e0 * f2, n2 = e0 * f1 - e1 * f0;
    for (const size_t i : {ia, ib, ic}) {
      sum[i] += n0;
      sum[i + 1] += n1;
      sum[i + 2] += n2;
    }
  }
  // Copies whose own normals face apart (lips touching at rest) stay apart.
  std::vector<std::array<double, 3>> own;
  for (const std::vector<int>& group : seam_groups) {
    own.clear();
    for (const int v : group) own.push_back({sum[3 * v], sum[3 * v + 1], sum[3 * v + 2]});
    for (size_t i = 0; i < group.size(); ++i)
      for (size_t j = 0; j < group.size(); ++j)
        if (j != i && own[i][0] * own[j][0] + own[i][1] * own[j][1] + own[i][2] * own[j][2] > 0)
          for (size_t c = 0; c < 3; ++c) sum[3 * static_cast<size_t>(group[i]) + c] += own[j][c];
  }
  for (size_t v = 0; v < vertex_count; ++v) {
    double* r = sum + 3 * v;
    const double len = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    if (len > 0)
      for (size_t c = 0; c < 3; ++c) r[c] /= len;
  }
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
