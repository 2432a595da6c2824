#include "host/method/auto_regions.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>
#include <random>
#include <sstream>
#include <thread>

#include "compute/math/parallel_for.h"
#include "host/core/atomic_file.h"
#include "host/core/mesh.h"
#include "host/core/mesh_ops.h"

namespace keysmith {
namespace {

// Row-major features: row i is triangle i's feature vector, contiguous.
using Features = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Squared distance between two feature rows, summed left to right: the order
// in which Eigen evaluates `(C.rowwise() - x).rowwise().squaredNorm()` on the
// column-major matrices the labels were first computed with (a row of a
// column-major matrix is not contiguous, so Eigen neither vectorises nor
// reorders that sum). The published labels depend on these exact roundings.
double squared_distance(const double* a, const double* b, Eigen::Index d) {
  double s = 0;  // 0 + t0 == t0 exactly, t0 >= 0
  for (Eigen::Index j = 0; j < d; ++j) {
    const double t = a[j] - b[j];
    s += t * t;
  }
  return s;
}

// The centres of one k-means run, row-major, in groups of nearby centres
// (for the bounds of kmeans_once), with a copy of the leading (position)
// columns in group order, column-major: those columns dominate every
// distance, and their partial sums over a group's centres at once vectorise.
class Centres {
 public:
  Centres(int k, Eigen::Index d)
      : k_(k),
        d_(d),
        lead_(std::min<Eigen::Index>(d, 3)),
        C_(k, d),
        lead_t_(static_cast<size_t>(lead_ * k)),
        order_(static_cast<size_t>(k)),
        begin_{0, k},
        group_(static_cast<size_t>(k), 0) {
    std::iota(order_.begin(), order_.end(), 0);
  }

  int count() const { return k_; }
  int groups() const { return static_cast<int>(begin_.size()) - 1; }
  int group(int c) const { return group_[static_cast<size_t>(c)]; }
  // Group g holds the centres at positions [begin(g), begin(g + 1)).
  int begin(int g) const { return begin_[static_cast<size_t>(g)]; }
  int at(int position) const { return order_[static_cast<size_t>(position)]; }
  double* row(int c) { return C_.row(c).data(); }
  const double* row(int c) const { return C_.row(c).data(); }
  double distance2(int c, const double* x) const { return squared_distance(row(c), x, d_); }

  // Groups of nearby centres: a few Lloyd iterations on the centres
  // themselves, seeded with the first `count` (k-means++ spreads those). Any
  // grouping gives the same labels; a spatial one gives tight group bounds.
  void make_groups(int count) {
    count = std::clamp(count, 1, k_);
    Features seed = C_.topRows(count);
    for (int iter = 0; iter < 5; ++iter) {
      for (int c = 0; c < k_; ++c) {
        int best = 0;
        for (int g = 1; g < count; ++g)
          if (squared_distance(row(c), seed.row(g).data(), d_) < squared_distance(row(c), seed.row(best).data(), d_))
            best = g;
        group_[static_cast<size_t>(c)] = best;
      }
      seed.setZero();
      std::vector<int> size(static_cast<size_t>(count), 0);
      for (int c = 0; c < k_; ++c) seed.row(group(c)) += C_.row(c), ++size[static_cast<size_t>(group(c))];
      for (int g = 0; g < count; ++g)
        if (size[static_cast<size_t>(g)] > 0) seed.row(g) /= size[static_cast<size_t>(g)];
    }
    std::stable_sort(order_.begin(), order_.end(), [&](int a, int b) { return group(a) < group(b); });
    begin_.assign(static_cast<size_t>(count) + 1, 0);
    for (int c = 0; c < k_; ++c) ++begin_[static_cast<size_t>(group(c)) + 1];
    for (int g = 0; g < count; ++g) begin_[static_cast<size_t>(g) + 1] += begin_[static_cast<size_t>(g)];
  }

  void update_lead() {
    for (Eigen::Index j = 0; j < lead_; ++j)
      for (int q = 0; q < k_; ++q) lead_t_[static_cast<size_t>(j * k_ + q)] = C_(at(q), j);
  }

  // The centre nearest to x among `guess` and the centres at positions
  // [first[t], last[t]) for t < ranges: the lowest index among those at the
  // smallest squared distance, which is minCoeff's choice. The distance to
  // `guess` (the likely winner) is a first bound. A centre whose partial sum
  // already exceeds the smallest distance so far is not the nearest: the
  // terms are >= 0 and rounding is monotone, so its full sum, accumulated in
  // the same order, would exceed it too. The others are summed in full and
  // compared on (distance, index), so the result does not depend on the
  // guess. bound[q] gets, for each searched position q, a lower bound on the
  // squared distance (exact for the guess and the centres summed in full).
  // `guess_distance2` is distance2(guess, x); `survivors` is scratch of
  // count() entries. Returns the nearest centre; `distance2` its squared
  // distance.
  int nearest(const double* x, int guess, double guess_distance2, const int* first, const int* last, int ranges,
              double* bound, int* survivors, double& distance2) const {
    int best = guess;
    distance2 = guess_distance2;
    const double limit = distance2;
    int count = 0;
    for (int t = 0; t < ranges; ++t) {
      lead_partials(x, first[t], last[t], bound);
      for (int q = first[t]; q < last[t]; ++q) {  // branch-free: most centres fail
        survivors[count] = q;
        count += bound[q] <= limit;
      }
    }
    for (int i = 0; i < count; ++i) {
      const int q = survivors[i], c = at(q);
      if (c == guess) {
        bound[q] = limit;
        continue;
      }
      double s = bound[q];
      const double* centre = row(c);
      for (Eigen::Index j = lead_; j < d_ && s <= distance2; ++j) {
        const double t = centre[j] - x[j];
        s += t * t;
      }
      bound[q] = s;
      if (s < distance2 || (s == distance2 && c < best)) distance2 = s, best = c;
    }
    return best;
  }

 private:
  // bound[q] for q in [first, last): the sum of the first lead_ terms of
  // squared_distance(at(q), x), in its order.
  void lead_partials(const double* x, int first, int last, double* bound) const {
    const double* c0 = lead_t_.data();
    if (lead_ == 3) {
      const double *c1 = c0 + k_, *c2 = c1 + k_;
      for (int q = first; q < last; ++q) {
        const double t0 = c0[q] - x[0], t1 = c1[q] - x[1], t2 = c2[q] - x[2];
        double s = t0 * t0;
        s += t1 * t1;
        s += t2 * t2;
        bound[q] = s;
      }
      return;
    }
    std::fill(bound + first, bound + last, 0.0);
    for (Eigen::Index j = 0; j < lead_; ++j)
      for (int q = first; q < last; ++q) {
        const double t = c0[j * k_ + q] - x[j];
        bound[q] += t * t;
      }
  }

  int k_;
  Eigen::Index d_, lead_;
  Features C_;
  std::vector<double> lead_t_;
  std::vector<int> order_, begin_, group_;  // position -> centre; group starts; centre -> group
};

struct KMeansRun {
  double inertia = 0;
  std::optional<Centres> centres;
  std::vector<int> label;  // per row of the clustered features
};

// Lloyd's k-means with k-means++ seeding on the rows of X; `inertia` is the
// sum of squared distances to the assigned centres. Every value that decides
// a choice (the seeding weights, the distances, the centres, the inertia) is
// computed with the same operations in the same order as the first, Eigen
// expression version of this function, so the labels are bit-for-bit those.
//
// Most rows keep their centre from one iteration to the next. As in the
// Yinyang k-means of Ding et al. (2015), each row carries an upper bound on
// the distance to its centre and, per group of nearby centres, a lower bound
// on the distance to the group's other centres, moved by the centres'
// displacements (triangle inequality). A group whose bound exceeds the upper
// bound by a margin far above the rounding of the distances (relative 1e-9,
// and `tolerance`, absolute) cannot hold the computed nearest centre and is
// not searched; a row with no such group is not revisited.
KMeansRun kmeans_once(const Features& X, int k, unsigned seed, double tolerance) {
  const Eigen::Index n = X.rows(), d = X.cols();
  std::mt19937 rng(seed);
  KMeansRun run;
  Centres& C = run.centres.emplace(k, d);
  auto x = [&](Eigen::Index i) { return X.row(i).data(); };
  std::copy_n(x(std::uniform_int_distribution<Eigen::Index>(0, n - 1)(rng)), d, C.row(0));
  std::vector<double> d2(static_cast<size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) d2[static_cast<size_t>(i)] = C.distance2(0, x(i));
  for (int c = 1; c < k; ++c) {
    std::discrete_distribution<Eigen::Index> pick(d2.begin(), d2.end());
    std::copy_n(x(pick(rng)), d, C.row(c));
    const double* centre = C.row(c);
    for (Eigen::Index i = 0; i < n; ++i) {
      // min(d2, |x - centre|^2): once the partial sum reaches d2 the minimum
      // is d2 whatever the remaining (>= 0) terms add.
      double& best = d2[static_cast<size_t>(i)];
      const double* xi = x(i);
      double s = 0;
      for (Eigen::Index j = 0; j < d && s < best; ++j) {
        const double t = xi[j] - centre[j];
        s += t * t;
      }
      best = std::min(best, s);
    }
  }
  C.make_groups((k + 5) / 10);
  C.update_lead();

  const int G = C.groups();
  std::vector<int>& label = run.label;
  label.assign(static_cast<size_t>(n), 0);
  std::vector<double> upper(static_cast<size_t>(n)), lower(static_cast<size_t>(n * G));
  std::vector<double> bound(static_cast<size_t>(k)), moved(static_cast<size_t>(k)), drift(static_cast<size_t>(G));
  std::vector<int> survivors(static_cast<size_t>(k)), group(static_cast<size_t>(G)), first(static_cast<size_t>(G)),
      last(static_cast<size_t>(G));
  Features sum(k, d);
  std::vector<double> count(static_cast<size_t>(k)), old(static_cast<size_t>(d));
  for (int iter = 0; iter < 50; ++iter) {
    bool changed = false;
    for (Eigen::Index i = 0; i < n; ++i) {
      const auto u = static_cast<size_t>(i);
      int& l = label[u];
      double* low = lower.data() + u * static_cast<size_t>(G);
      // The groups to search: all at first, then those that may hold a
      // centre nearer than l's.
      int ranges = 0;
      auto search = [&](bool all) {
        const double limit = upper[u] * (1 + 1e-9) + tolerance;
        ranges = 0;
        for (int g = 0; g < G; ++g)
          if (C.begin(g) < C.begin(g + 1) && (all || low[g] <= limit)) {
            const auto t = static_cast<size_t>(ranges++);
            group[t] = g, first[t] = C.begin(g), last[t] = C.begin(g + 1);
          }
      };
      double own2 = 0;  // squared distance to l
      if (iter == 0) {
        own2 = C.distance2(l, x(i));
        search(true);
      } else {
        search(false);
        if (ranges == 0) continue;
        own2 = C.distance2(l, x(i));
        upper[u] = std::sqrt(own2);
        search(false);
        if (ranges == 0) continue;
      }
      double best2 = 0;
      const int best =
          C.nearest(x(i), l, own2, first.data(), last.data(), ranges, bound.data(), survivors.data(), best2);
      upper[u] = std::sqrt(best2);
      // The searched groups' bounds, from their centres other than the
      // nearest; the old centre, if it lost, joins its group's bound.
      for (size_t t = 0; t < static_cast<size_t>(ranges); ++t) {
        double m = std::numeric_limits<double>::infinity();
        for (int q = first[t]; q < last[t]; ++q)
          if (C.at(q) != best) m = std::min(m, bound[static_cast<size_t>(q)]);
        low[group[t]] = std::sqrt(m);
      }
      if (best != l) {
        low[C.group(l)] = std::min(low[C.group(l)], std::sqrt(own2));
        l = best, changed = true;
      }
    }
    sum.setZero();
    std::fill(count.begin(), count.end(), 0.0);
    for (Eigen::Index i = 0; i < n; ++i) {
      const int l = label[static_cast<size_t>(i)];
      sum.row(l) += X.row(i);
      count[static_cast<size_t>(l)] += 1;
    }
    for (int c = 0; c < k; ++c) {
      const auto u = static_cast<size_t>(c);
      moved[u] = 0;
      if (!(count[u] > 0)) continue;
      double* centre = C.row(c);
      std::copy_n(centre, d, old.data());
      for (Eigen::Index j = 0; j < d; ++j) centre[j] = sum(c, j) / count[u];
      moved[u] = std::sqrt(squared_distance(centre, old.data(), d));
    }
    C.update_lead();
    if (!changed) break;
    // The bounds follow the centres: a row's own centre moved by moved[l],
    // the others in group g by at most the group's largest move.
    std::fill(drift.begin(), drift.end(), 0.0);
    for (int c = 0; c < k; ++c) {
      double& g = drift[static_cast<size_t>(C.group(c))];
      g = std::max(g, moved[static_cast<size_t>(c)]);
    }
    for (size_t i = 0; i < upper.size(); ++i) {
      upper[i] += moved[static_cast<size_t>(label[i])];
      double* low = lower.data() + i * static_cast<size_t>(G);
      for (int g = 0; g < G; ++g) low[g] -= drift[static_cast<size_t>(g)];
    }
  }
  for (Eigen::Index i = 0; i < n; ++i) run.inertia += C.distance2(label[static_cast<size_t>(i)], x(i));
  return run;
}

// Calls body(t) for t in [0, n) on `threads` threads, each taking the next
// index when it is done: runs of uneven length (k-means restarts) still share
// the cores evenly. Each index is handled once, by one thread.
template <class Body>
void for_each_index(long n, int threads, Body&& body) {
  std::atomic<long> next{0};
  parallel_for(
      std::min<long>(n, threads),
      [&](long) {
        for (long t; (t = next++) < n;) body(t);
      },
      1);
}

// The best of several seeded k-means runs: one run can settle in a poor local
// minimum (two seeds in one area, two areas under one centre). On large meshes
// the centres are found on an evenly strided subsample of `max_rows` rows and
// every row then joins its nearest centre, which keeps the cost bounded. The
// runs go in parallel; the best is chosen in restart order (ties: the lower
// restart), so the labels do not depend on `threads`.
Eigen::VectorXi kmeans(const Features& X, int k, unsigned seed, int restarts, int threads,
                       Eigen::Index max_rows = 6000) {
  const Eigen::Index stride = std::max<Eigen::Index>(1, X.rows() / max_rows);
  Features sample((X.rows() + stride - 1) / stride, X.cols());
  for (Eigen::Index i = 0; i < sample.rows(); ++i) sample.row(i) = X.row(i * stride);
  const int kk = std::min<int>(k, static_cast<int>(sample.rows()));
  // Every distance between rows and centres (averages of rows) is at most the
  // diagonal of the rows' bounding box: the bounds' rounding is relative to it.
  const double tolerance = 1e-9 * (sample.colwise().maxCoeff() - sample.colwise().minCoeff()).norm();
  std::vector<KMeansRun> runs(static_cast<size_t>(std::max(restarts, 1)));
  for_each_index(static_cast<long>(runs.size()), threads, [&](long r) {
    runs[static_cast<size_t>(r)] = kmeans_once(sample, kk, seed + static_cast<unsigned>(r), tolerance);
  });
  const KMeansRun* best = &runs.front();  // if every inertia is NaN
  double best_inertia = std::numeric_limits<double>::infinity();
  for (const KMeansRun& run : runs)
    if (run.inertia < best_inertia) best_inertia = run.inertia, best = &run;
  const Centres& C = *best->centres;

  // Every row joins its nearest centre; its sample row's label (a neighbour in
  // mesh order, usually in the same region) is the first guess.
  Eigen::VectorXi label(X.rows());
  const long block = 1024, blocks = static_cast<long>((X.rows() + block - 1) / block);
  for_each_index(blocks, threads, [&](long b) {
    std::vector<double> bound(static_cast<size_t>(C.count()));
    std::vector<int> survivors(static_cast<size_t>(C.count()));
    const int first = 0, last = C.count();
    double distance2 = 0;
    const Eigen::Index end = std::min<Eigen::Index>(X.rows(), (b + 1) * block);
    for (Eigen::Index i = b * block; i < end; ++i) {
      const size_t s = static_cast<size_t>(std::min<Eigen::Index>(i / stride, sample.rows() - 1));
      const double* xi = X.row(i).data();
      const int guess = best->label[s];
      label(i) =
          C.nearest(xi, guess, C.distance2(guess, xi), &first, &last, 1, bound.data(), survivors.data(), distance2);
    }
  });
  return label;
}

// Makes every label one connected patch: each label keeps its largest
// component; smaller components, and any below `min_size`, join the neighbour
// label they share most edges with (ties: the lowest label). Repeats until
// nothing changes. Labels are small (< k), so per-label tables are vectors.
void make_connected(Eigen::VectorXi& label, const std::vector<std::vector<int>>& adj, int min_size) {
  const int n = static_cast<int>(label.size());
  if (n == 0) return;
  const auto labels = static_cast<size_t>(label.maxCoeff()) + 1;
  std::vector<int> component(static_cast<size_t>(n));
  std::vector<int> order;               // triangles, component by component
  std::vector<size_t> begin;            // component c is order[begin[c], begin[c + 1])
  std::vector<size_t> largest(labels);  // label -> size of its largest component
  std::vector<char> kept(labels);       // label -> its largest component has been kept
  std::vector<int> shared(labels, 0);   // edges shared with each other label
  std::vector<int> touched, stack;
  order.reserve(static_cast<size_t>(n));
  for (int pass = 0; pass < 20; ++pass) {
    std::fill(component.begin(), component.end(), -1);
    order.clear();
    begin.clear();
    for (int s = 0; s < n; ++s) {
      if (component[static_cast<size_t>(s)] >= 0) continue;
      const int id = static_cast<int>(begin.size());
      begin.push_back(order.size());
      stack.assign(1, s);
      component[static_cast<size_t>(s)] = id;
      while (!stack.empty()) {
        const int t = stack.back();
        stack.pop_back();
        order.push_back(t);
        for (int u : adj[static_cast<size_t>(t)])
          if (component[static_cast<size_t>(u)] < 0 && label(u) == label(t))
            component[static_cast<size_t>(u)] = id, stack.push_back(u);
      }
    }
    begin.push_back(order.size());
    const size_t components = begin.size() - 1;
    std::fill(largest.begin(), largest.end(), 0);
    std::fill(kept.begin(), kept.end(), 0);
    for (size_t c = 0; c < components; ++c) {
      const auto own = static_cast<size_t>(label(order[begin[c]]));
      largest[own] = std::max(largest[own], begin[c + 1] - begin[c]);
    }
    bool changed = false;
    for (size_t c = 0; c < components; ++c) {
      const int* m = order.data() + begin[c];
      const size_t size = begin[c + 1] - begin[c];
      const int own = label(m[0]);
      if (size == largest[static_cast<size_t>(own)] && !kept[static_cast<size_t>(own)] &&
          static_cast<int>(size) >= min_size) {
        kept[static_cast<size_t>(own)] = 1;
        continue;
      }
      for (size_t q = 0; q < size; ++q)
        for (int u : adj[static_cast<size_t>(m[q])])
          if (label(u) != own && shared[static_cast<size_t>(label(u))]++ == 0) touched.push_back(label(u));
      if (touched.empty()) continue;  // an isolated piece of the mesh keeps its label
      int to = touched.front();
      for (int l : touched) {
        const int a = shared[static_cast<size_t>(l)], b = shared[static_cast<size_t>(to)];
        if (a > b || (a == b && l < to)) to = l;
      }
      for (int l : touched) shared[static_cast<size_t>(l)] = 0;
      touched.clear();
      for (size_t q = 0; q < size; ++q) label(m[q]) = to;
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
  // The file's bounding box, not principal_diagonal: the regions stay those
  // the defaults of --regions auto were chosen with. They are the same for a
  // moved or scaled target, not for a turned one (docs/method.md, "Invariances").
  const double diag = bounding_box_diagonal(V);
  const auto fields = static_cast<Eigen::Index>(displacements.size());
  // Features: centroid / diagonal, and each field's centroid displacement
  // divided by that field's largest displacement, so every example counts
  // alike whatever its amplitude.
  Features X(m, 3 + 3 * fields);
  const Eigen::MatrixXd centroid = triangle_centroids(V, F);
  for (Eigen::Index i = 0; i < m; ++i) X.block<1, 3>(i, 0) = options.position_weight * centroid.row(i) / diag;
  for (Eigen::Index f = 0; f < fields; ++f) {
    const Eigen::MatrixXd& D = displacements[static_cast<size_t>(f)];
    const double scale = std::max(D.rowwise().norm().maxCoeff(), 1e-300);
    for (Eigen::Index i = 0; i < m; ++i)
      X.block<1, 3>(i, 3 + 3 * f) = (D.row(F(i, 0)) + D.row(F(i, 1)) + D.row(F(i, 2))) / (3.0 * scale);
  }
  const int threads =
      options.threads > 0 ? options.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  Eigen::VectorXi label = kmeans(X, k, options.seed, options.restarts, threads);
  const auto adj = triangle_adjacency(F);
  make_connected(label, adj, static_cast<int>(options.min_component_share * static_cast<double>(m) / k));

  // Renumber 0..count-1 in order of first appearance.
  Regions regions;
  regions.triangle_region.resize(m);
  std::vector<int> renumber(m > 0 ? static_cast<size_t>(label.maxCoeff()) + 1 : 0, -1);
  int count = 0;
  for (Eigen::Index i = 0; i < m; ++i) {
    int& to = renumber[static_cast<size_t>(label(i))];
    if (to < 0) to = count++;
    regions.triangle_region(i) = to;
  }
  regions.count = count;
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
