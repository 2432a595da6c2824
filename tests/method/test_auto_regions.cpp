// Automatic regions: on a synthetic face whose expressions move known separate
// areas, the segmentation recovers those areas as connected patches.
#include <gtest/gtest.h>

#include <map>

#include "host/method/auto_regions.h"
#include "tests/support/synthetic_face.h"

namespace ks = keysmith;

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
