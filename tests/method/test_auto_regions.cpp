// Automatic regions: on a synthetic face whose expressions move known separate
// areas, the segmentation recovers those areas as connected patches; the
// labels are bit for bit those of the first, plain implementation, whatever
// the thread count.
#include <gtest/gtest.h>

#include <limits>
#include <map>
#include <random>
#include <set>

#include "host/core/mesh_ops.h"
#include "host/method/auto_regions.h"
#include "tests/support/synthetic_face.h"

namespace ks = keysmith;

namespace {

// The first implementation of automatic_regions (Eigen expressions, one
// restart after another, std::map), kept as the oracle: the published
// fidelity tables depend on its labels, so the optimised one must return the
// very same.
namespace reference {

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

Eigen::VectorXi kmeans(const Eigen::MatrixXd& X, int k, unsigned seed, int restarts) {
  const Eigen::Index stride = std::max<Eigen::Index>(1, X.rows() / 6000);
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
    std::map<int, size_t> largest;
    for (const auto& m : members) largest[label(m.front())] = std::max(largest[label(m.front())], m.size());
    bool changed = false;
    std::map<int, bool> kept;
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
      if (shared.empty()) continue;
      const int to = std::max_element(shared.begin(), shared.end(), [](const auto& a, const auto& b) {
                       return a.second < b.second;
                     })->first;
      for (int t : m) label(t) = to;
      changed = true;
    }
    if (!changed) break;
  }
}

ks::Regions automatic_regions(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F,
                              const std::vector<Eigen::MatrixXd>& displacements, const ks::AutoRegionOptions& options) {
  const Eigen::Index m = F.rows();
  const int k = static_cast<int>(std::clamp<Eigen::Index>(options.count, 1, m));
  const double diag = ks::bounding_box_diagonal(V);
  const auto fields = static_cast<Eigen::Index>(displacements.size());
  Eigen::MatrixXd X(m, 3 + 3 * fields);
  const Eigen::MatrixXd centroid = ks::triangle_centroids(V, F);
  for (Eigen::Index i = 0; i < m; ++i) X.block<1, 3>(i, 0) = options.position_weight * centroid.row(i) / diag;
  for (Eigen::Index f = 0; f < fields; ++f) {
    const Eigen::MatrixXd& D = displacements[static_cast<size_t>(f)];
    const double scale = std::max(D.rowwise().norm().maxCoeff(), 1e-300);
    for (Eigen::Index i = 0; i < m; ++i)
      X.block<1, 3>(i, 3 + 3 * f) = (D.row(F(i, 0)) + D.row(F(i, 1)) + D.row(F(i, 2))) / (3.0 * scale);
  }
  Eigen::VectorXi label = kmeans(X, k, options.seed, options.restarts);
  make_connected(label, ks::triangle_adjacency(F),
                 static_cast<int>(options.min_component_share * static_cast<double>(m) / k));
  std::map<int, int> renumber;
  for (Eigen::Index i = 0; i < m; ++i)
    if (!renumber.count(label(i))) renumber[label(i)] = static_cast<int>(renumber.size());
  ks::Regions regions;
  regions.triangle_region.resize(m);
  for (Eigen::Index i = 0; i < m; ++i) regions.triangle_region(i) = renumber[label(i)];
  regions.count = static_cast<int>(renumber.size());
  return regions;
}

}  // namespace reference

// Expressions on the dome grid: bumps here and there, in different directions.
std::vector<Eigen::MatrixXd> bump_fields(const Eigen::MatrixXd& V, int count) {
  const std::vector<Eigen::MatrixXd> all = {
      ks::testing::bump(V, 0.3, 0.3, 0.3, {0, 0, 0.1}), ks::testing::bump(V, -0.4, -0.2, 0.3, {0.1, 0, 0}),
      ks::testing::bump(V, 0.0, -0.6, 0.5, {0, -0.05, 0.08}), ks::testing::bump(V, -0.5, 0.5, 0.2, {0.02, 0.1, 0}),
      ks::testing::bump(V, 0.6, -0.1, 0.4, {-0.06, 0, 0.03})};
  return {all.begin(), all.begin() + count};
}

}  // namespace

TEST(AutoRegions, RecoversAreasThatMoveTogether) {
  const ks::Mesh face = ks::testing::dome_grid(41);
  // Three areas: upper left, upper right, lower half; each moved by its own
  // expressions, in different directions, nothing else moving there.
  auto area = [](double x, double y) { return y < 0 ? 2 : (x < 0 ? 0 : 1); };
  std::vector<Eigen::MatrixXd> fields(4, Eigen::MatrixXd::Zero(face.V.rows(), 3));
  for (Eigen::Index v = 0; v < face.V.rows(); ++v) {
    const double x = face.V(v, 0), y = face.V(v, 1);
    const int a = area(x, y);
    const double fall = 1.0 - 0.3 * std::abs(x);  // not constant inside an area
    if (a == 0) fields[0].row(v) << 0, 0.1 * fall, 0;
    if (a == 1) fields[1].row(v) << 0.1 * fall, 0, 0.05;
    if (a == 2) fields[2].row(v) << 0, -0.1 * fall, 0.02, fields[3].row(v) << 0.03, 0, 0.08 * fall;
  }
  ks::AutoRegionOptions options;
  options.count = 3;
  options.position_weight = 0.2;
  const ks::Regions regions = ks::automatic_regions(face.V, face.F, fields, options);
  ASSERT_EQ(regions.count, 3);

  // Majority label of each true area, and how many triangles agree with it.
  std::map<int, std::map<int, int>> votes;
  std::map<int, int> size;
  for (Eigen::Index i = 0; i < face.F.rows(); ++i) {
    Eigen::RowVector3d c = (face.V.row(face.F(i, 0)) + face.V.row(face.F(i, 1)) + face.V.row(face.F(i, 2))) / 3;
    const int a = area(c(0), c(1));
    ++votes[a][regions.triangle_region(i)];
    ++size[a];
  }
  std::set<int> majority_labels;
  for (auto& [a, v] : votes) {
    auto best = std::max_element(v.begin(), v.end(), [](auto& l, auto& r) { return l.second < r.second; });
    majority_labels.insert(best->first);
    // Triangles straddling an area border may go either way: 95% must agree.
    EXPECT_GT(best->second, 0.95 * size[a]) << "area " << a;
  }
  EXPECT_EQ(majority_labels.size(), 3u);  // one region per area
}

TEST(AutoRegions, RegionsAreConnectedAndDeterministic) {
  const ks::Mesh face = ks::testing::dome_grid(31);
  std::vector<Eigen::MatrixXd> fields = {ks::testing::bump(face.V, 0.3, 0.3, 0.3, {0, 0, 0.1}),
                                         ks::testing::bump(face.V, -0.4, -0.2, 0.3, {0.1, 0, 0})};
  ks::AutoRegionOptions options;
  options.count = 8;
  const ks::Regions a = ks::automatic_regions(face.V, face.F, fields, options);
  const ks::Regions b = ks::automatic_regions(face.V, face.F, fields, options);
  EXPECT_EQ(a.triangle_region, b.triangle_region);
  // Flood fill inside each label from one triangle reaches all of that label.
  const Eigen::Index m = face.F.rows();
  std::map<std::pair<int, int>, std::vector<int>> edges;
  for (int i = 0; i < m; ++i)
    for (int c = 0; c < 3; ++c) {
      int p = face.F(i, c), q = face.F(i, (c + 1) % 3);
      edges[{std::min(p, q), std::max(p, q)}].push_back(i);
    }
  std::vector<std::vector<int>> adj(static_cast<size_t>(m));
  for (auto& [e, t] : edges)
    if (t.size() == 2) adj[static_cast<size_t>(t[0])].push_back(t[1]), adj[static_cast<size_t>(t[1])].push_back(t[0]);
  for (int r = 0; r < a.count; ++r) {
    int start = -1, total = 0;
    for (int i = 0; i < m; ++i)
      if (a.triangle_region(i) == r) ++total, start = start < 0 ? i : start;
    ASSERT_GE(start, 0);
    std::vector<char> seen(static_cast<size_t>(m), 0);
    std::vector<int> stack = {start};
    seen[static_cast<size_t>(start)] = 1;
    int reached = 0;
    while (!stack.empty()) {
      int t = stack.back();
      stack.pop_back();
      ++reached;
      for (int u : adj[static_cast<size_t>(t)])
        if (!seen[static_cast<size_t>(u)] && a.triangle_region(u) == r)
          seen[static_cast<size_t>(u)] = 1, stack.push_back(u);
    }
    EXPECT_EQ(reached, total) << "region " << r;
  }
}

TEST(AutoRegions, LabelsAreThoseOfTheFirstImplementation) {
  // The grid's regular spacing makes exact distance ties, which the first
  // index wins in both; 80 x 80 vertices (12,482 triangles) make k-means run
  // on a strided subsample; position weight 0.2 lets motion decide.
  struct Case {
    int grid, fields, count;
    double position_weight;
  };
  for (const Case& c : {Case{31, 3, 8, ks::kCompactRegionPositionWeight}, Case{31, 5, 24, 0.2}, Case{31, 1, 5, 0.0},
                        Case{80, 5, 16, ks::kCompactRegionPositionWeight}}) {
    const ks::Mesh face = ks::testing::dome_grid(c.grid);
    const std::vector<Eigen::MatrixXd> fields = bump_fields(face.V, c.fields);
    ks::AutoRegionOptions options;
    options.count = c.count;
    options.position_weight = c.position_weight;
    const ks::Regions fast = ks::automatic_regions(face.V, face.F, fields, options);
    const ks::Regions first = reference::automatic_regions(face.V, face.F, fields, options);
    EXPECT_EQ(fast.count, first.count) << c.grid << " " << c.count;
    EXPECT_EQ(fast.triangle_region, first.triangle_region) << c.grid << " " << c.count;
  }
}

TEST(AutoRegions, LabelsDoNotDependOnTheThreadCount) {
  const ks::Mesh face = ks::testing::dome_grid(80);
  const std::vector<Eigen::MatrixXd> fields = bump_fields(face.V, 5);
  ks::AutoRegionOptions options;
  options.count = 24;
  options.threads = 1;
  const ks::Regions one = ks::automatic_regions(face.V, face.F, fields, options);
  for (int threads : {2, 3, 8}) {
    options.threads = threads;
    EXPECT_EQ(ks::automatic_regions(face.V, face.F, fields, options).triangle_region, one.triangle_region)
        << threads << " threads";
  }
}

TEST(AutoRegions, ExactTiesGoToTheLowerCentreAsBefore) {
  // A flat grid of spacing 3 over 81 x 108 (diagonal 135), position weight 135:
  // the features are the integer centroids, the seeds are features, so many
  // rows are exactly as far from two seeds; minCoeff gave them the first.
  ks::Mesh grid;
  const int columns = 28, rows = 37;
  grid.V.resize(columns * rows, 3);
  for (int j = 0; j < rows; ++j)
    for (int i = 0; i < columns; ++i) grid.V.row(j * columns + i) << 3.0 * i, 3.0 * j, 0.0;
  grid.F.resize(2 * (columns - 1) * (rows - 1), 3);
  for (int j = 0, t = 0; j + 1 < rows; ++j)
    for (int i = 0; i + 1 < columns; ++i) {
      const int a = j * columns + i;
      grid.F.row(t++) << a, a + 1, a + columns + 1;
      grid.F.row(t++) << a, a + columns + 1, a + columns;
    }
  for (int count : {8, 24, 40, 72}) {
    ks::AutoRegionOptions options;
    options.count = count;
    options.position_weight = 135;
    EXPECT_EQ(ks::automatic_regions(grid.V, grid.F, {}, options).triangle_region,
              reference::automatic_regions(grid.V, grid.F, {}, options).triangle_region)
        << count;
  }
}
