#include "host/method/auto_regions.h"

#include <algorithm>
#include <limits>
#include <map>
#include <numeric>
#include <random>
#include <sstream>

#include "host/core/atomic_file.h"
#include "host/core/mesh.h"
#include "host/core/mesh_ops.h"

namespace keysmith {
namespace {

// Lloyd's k-means with k-means++ seeding on the rows of X; `inertia` gets the
// sum of squared distances to the assigned centres.
Eigen::VectorXi kmeans_once(const Eigen::MatrixXd& X, int k, unsigned seed, double& inertia, Eigen::MatrixXd& C) {
  const Eigen::Index n = X.rows();
  std::mt19937 rng(seed);
  C.resize(k, X.cols());
  C.row(0) = X.row(std::uniform_int_distribution<Eigen::Index>(0, n - 1)(rng));
  Eigen::VectorXd d2 = (X.rowwise() - C.row(0)).rowwise().squaredNorm();
  for (int c = 1; c < k; ++c) {
    std::discrete_distribution<Eigen::Index> pick(d2.data(), d2.data() + n);
    C.row(c) = X.row(pick(rng));
    d2 = d2.cwiseMin((X.rowwise() - C.row(c)).rowwise().squaredNorm());
  }
  Eigen::VectorXi label = Eigen::VectorXi::Zero(n);
  for (int iter = 0; iter < 50; ++iter) {
    bool changed = false;
    for (Eigen::Index i = 0; i < n; ++i) {
      Eigen::Index best;
      (C.rowwise() - X.row(i)).rowwise().squaredNorm().minCoeff(&best);
      if (label(i) != best) label(i) = static_cast<int>(best), changed = true;
    }
    Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(k, X.cols());
    Eigen::VectorXd count = Eigen::VectorXd::Zero(k);
    for (Eigen::Index i = 0; i < n; ++i) sum.row(label(i)) += X.row(i), count(label(i)) += 1;
    for (int c = 0; c < k; ++c)
      if (count(c) > 0) C.row(c) = sum.row(c) / count(c);
    if (!changed) break;
  }
  inertia = 0;
  for (Eigen::Index i = 0; i < n; ++i) inertia += (X.row(i) - C.row(label(i))).squaredNorm();
  return label;
}

// The best of several seeded k-means runs: one run can settle in a poor local
// minimum (two seeds in one area, two areas under one centre). On large meshes
// the centres are found on an evenly strided subsample of `max_rows` rows and
// every row then joins its nearest centre, which keeps the cost bounded.
Eigen::VectorXi kmeans(const Eigen::MatrixXd& X, int k, unsigned seed, int restarts, Eigen::Index max_rows = 6000) {
  const Eigen::Index stride = std::max<Eigen::Index>(1, X.rows() / max_rows);
  Eigen::MatrixXd sample((X.rows() + stride - 1) / stride, X.cols());
  for (Eigen::Index i = 0; i < sample.rows(); ++i) sample.row(i) = X.row(i * stride);
  Eigen::MatrixXd best_centres;
  double best_inertia = std::numeric_limits<double>::infinity();
  for (int r = 0; r < restarts; ++r) {
    double inertia = 0;
    Eigen::MatrixXd C;
    kmeans_once(sample, std::min<int>(k, static_cast<int>(sample.rows())), seed + static_cast<unsigned>(r), inertia, C);
    if (inertia < best_inertia) best_inertia = inertia, best_centres = std::move(C);
  }
  Eigen::VectorXi label(X.rows());
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    Eigen::Index nearest;
    (best_centres.rowwise() - X.row(i)).rowwise().squaredNorm().minCoeff(&nearest);
    label(i) = static_cast<int>(nearest);
  }
  return label;
}

// Makes every label one connected patch: each label keeps its largest
// component; smaller components, and any below `min_size`, join the neighbour
// label they share most edges with. Repeats until nothing changes.
void make_connected(Eigen::VectorXi& label, const std::vector<std::vector<int>>& adj, int min_size) {
  const int n = static_cast<int>(label.size());
  for (int pass = 0; pass < 20; ++pass) {
    std::vector<int> component(static_cast<size_t>(n), -1);
    std::vector<std::vector<int>> members;
    for (int s = 0; s < n; ++s) {
      if (component[static_cast<size_t>(s)] >= 0) continue;
      const int id = static_cast<int>(members.size());
      members.emplace_back();
      std::vector<int> stack = {s};
      component[static_cast<size_t>(s)] = id;
      while (!stack.empty()) {
        const int t = stack.back();
        stack.pop_back();
        members.back().push_back(t);
        for (int u : adj[static_cast<size_t>(t)])
          if (component[static_cast<size_t>(u)] < 0 && label(u) == label(t))
            component[static_cast<size_t>(u)] = id, stack.push_back(u);
      }
    }
    std::map<int, size_t> largest;  // label -> size of its largest component
    for (const auto& m : members) largest[label(m.front())] = std::max(largest[label(m.front())], m.size());
    bool changed = false;
    std::map<int, bool> kept;  // label -> its largest component has been kept
    for (const auto& m : members) {
      const int own = label(m.front());
      if (m.size() == largest[own] && !kept[own] && static_cast<int>(m.size()) >= min_size) {
        kept[own] = true;
        continue;
      }
      std::map<int, int> shared;
      for (int t : m)
        for (int u : adj[static_cast<size_t>(t)])
          if (label(u) != own) ++shared[label(u)];
      if (shared.empty()) continue;  // an isolated piece of the mesh keeps its label
      const int to = std::max_element(shared.begin(), shared.end(), [](const auto& a, const auto& b) {
                       return a.second < b.second;
                     })->first;
      for (int t : m) label(t) = to;
      changed = true;
    }
    if (!changed) break;
  }
}

}  // namespace

Regions automatic_regions(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F,
                          const std::vector<Eigen::MatrixXd>& displacements, const AutoRegionOptions& options) {
  const Eigen::Index m = F.rows();
  const int k = static_cast<int>(std::clamp<Eigen::Index>(options.count, 1, m));
  const double diag = bounding_box_diagonal(V);
  const auto fields = static_cast<Eigen::Index>(displacements.size());
  // Features: centroid / diagonal, and each field's centroid displacement
  // divided by that field's largest displacement, so every example counts
  // alike whatever its amplitude.
  Eigen::MatrixXd X(m, 3 + 3 * fields);
  const Eigen::MatrixXd centroid = triangle_centroids(V, F);
  for (Eigen::Index i = 0; i < m; ++i) X.block<1, 3>(i, 0) = options.position_weight * centroid.row(i) / diag;
  for (Eigen::Index f = 0; f < fields; ++f) {
    const Eigen::MatrixXd& D = displacements[static_cast<size_t>(f)];
    const double scale = std::max(D.rowwise().norm().maxCoeff(), 1e-300);
    for (Eigen::Index i = 0; i < m; ++i)
      X.block<1, 3>(i, 3 + 3 * f) = (D.row(F(i, 0)) + D.row(F(i, 1)) + D.row(F(i, 2))) / (3.0 * scale);
  }
  Eigen::VectorXi label = kmeans(X, k, options.seed, options.restarts);
  const auto adj = triangle_adjacency(F);
  make_connected(label, adj, static_cast<int>(options.min_component_share * static_cast<double>(m) / k));

  // Renumber 0..count-1 in order of first appearance.
  std::map<int, int> renumber;
  for (Eigen::Index i = 0; i < m; ++i)
    if (!renumber.count(label(i))) renumber[label(i)] = static_cast<int>(renumber.size());
  Regions regions;
  regions.triangle_region.resize(m);
  for (Eigen::Index i = 0; i < m; ++i) regions.triangle_region(i) = renumber[label(i)];
  regions.count = static_cast<int>(renumber.size());
  std::ostringstream source;
  source << "automatic (" << k << " requested, from " << fields << " displacement fields)";
  regions.source = source.str();
  return regions;
}

std::vector<Eigen::MatrixXd> example_displacements(const BlendshapeSet& target,
                                                   const std::vector<std::string>& examples) {
  std::vector<Eigen::MatrixXd> fields;
  for (int k = 0; k < target.shape_count(); ++k) {
    const std::string& name = target.names[static_cast<size_t>(k)];
    if (!examples.empty() && std::find(examples.begin(), examples.end(), name) == examples.end()) continue;
    fields.push_back(target.shapes[static_cast<size_t>(k)] - target.neutral.V);
  }
  return fields;
}

void write_regions(const Regions& regions, const std::string& path) {
  std::ostringstream out;
  out << "# keysmith regions: one label per triangle (" << regions.triangle_region.size() << " triangles, "
      << regions.count << " regions)\n";
  for (Eigen::Index i = 0; i < regions.triangle_region.size(); ++i) out << regions.triangle_region(i) << "\n";
  write_text_atomically(path, out.str());
}

}  // namespace keysmith
