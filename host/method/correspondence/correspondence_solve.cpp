#include "host/method/correspondence/correspondence_solve.h"

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <numeric>
#include <unordered_map>

#include "compute/kernels.h"
#include "compute/math/triangle_math.h"
#include "host/core/closest_point.h"
#include "host/core/errors.h"
#include "host/core/mesh_ops.h"
#include "host/core/weld.h"
#include "host/method/correspondence/similarity.h"

namespace keysmith {
namespace {

using SpMat = Eigen::SparseMatrix<double>;
// Query normals from each vertex's own triangles: both meshes are welded first, so no seam copies are left to share.
constexpr Seams kQuerySeams = Seams::separate;
// C = D V^-1 (4 x 3) of one triangle: its gradient is T = [x1 x2 x3 x4] C, with
// x4 Sumner's fourth vertex and D the 4 x 3 map from corners to frame edges.
using Coefficients = Eigen::Matrix<double, 4, 3>;

Coefficients coefficients(const Eigen::Ref<const Eigen::RowVectorXd>& Vinv_row) {
  const tri::Mat3 Vinv = tri::unpack(Vinv_row);
  Coefficients C;
  C.row(0) = -(Vinv.row(0) + Vinv.row(1) + Vinv.row(2));
  C.row(1) = Vinv.row(0);
  C.row(2) = Vinv.row(1);
  C.row(3) = Vinv.row(2);
  return C;
}

double mean_edge_length(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F) {
  double total = 0;
  for (Eigen::Index t = 0; t < F.rows(); ++t)
    for (int c = 0; c < 3; ++c) total += (V.row(F(t, c)) - V.row(F(t, (c + 1) % 3))).norm();
  return F.rows() > 0 ? total / (3.0 * static_cast<double>(F.rows())) : 0.0;
}

// Step 2's least squares in normal-equation form over the source vertices and
// one fourth vertex per valid triangle. E_smooth and E_identity are fixed, so
// their matrix is assembled once and its sparsity pattern analysed once; each
// solve adds the closest-point weights on the diagonal, factors and
// back-substitutes x, y and z together (the terms act on each coordinate alike).
class Deformer {
 public:
  // `S0` aligned source (#V x 3) on triangles `F` with `rest` frames; `fixed`
  // vertices are held at `fixed_positions` (rows paired).
  Deformer(const Eigen::MatrixXd& S0, const RestFrames& rest, const std::vector<int>& fixed,
           const Eigen::MatrixXd& fixed_positions, const CorrespondenceOptions& o)
      : n_(static_cast<int>(S0.rows())) {
    const Eigen::MatrixXi& F = rest.F;
    const int m = static_cast<int>(F.rows());
    // Unknowns: vertices 0..n-1, then a fourth vertex per valid triangle.
    std::vector<int> fourth(static_cast<size_t>(m), -1);
    int unknowns = n_;
    std::vector<uint8_t> used(static_cast<size_t>(n_), 0);
    for (int t = 0; t < m; ++t)
      if (rest.valid[static_cast<size_t>(t)]) {
        fourth[static_cast<size_t>(t)] = unknowns++;
        for (int c = 0; c < 3; ++c) used[static_cast<size_t>(F(t, c))] = 1;
      }
    // Held: the markers, and vertices of no valid triangle (nothing else fixes them).
    Eigen::MatrixXd held(unknowns, 3);
    std::vector<uint8_t> is_held(static_cast<size_t>(unknowns), 0);
    for (size_t k = 0; k < fixed.size(); ++k) {
      is_held[static_cast<size_t>(fixed[k])] = 1;
      held.row(fixed[k]) = fixed_positions.row(static_cast<Eigen::Index>(k));
    }
    for (int v = 0; v < n_; ++v)
      if (!used[static_cast<size_t>(v)] && !is_held[static_cast<size_t>(v)]) {
        is_held[static_cast<size_t>(v)] = 1;
        held.row(v) = S0.row(v);
      }
    free_.assign(static_cast<size_t>(unknowns), -1);
    std::vector<int> held_index(static_cast<size_t>(unknowns), -1);
    int free_count = 0, held_count = 0;
    for (int u = 0; u < unknowns; ++u) {
      if (is_held[static_cast<size_t>(u)])
        held_index[static_cast<size_t>(u)] = held_count++;
      else
        free_[static_cast<size_t>(u)] = free_count++;
    }
    X_held_.resize(held_count, 3);
    for (int u = 0; u < unknowns; ++u)
      if (held_index[static_cast<size_t>(u)] >= 0) X_held_.row(held_index[static_cast<size_t>(u)]) = held.row(u);
    held_vertices_.clear();
    for (int v = 0; v < n_; ++v)
      if (is_held[static_cast<size_t>(v)]) held_vertices_.push_back(v);

    std::vector<Eigen::Triplet<double>> kff, kfh;
    b_.setZero(free_count, 3);
    const auto add = [&](int a, int b, double value) {
      const int fa = free_[static_cast<size_t>(a)];
      if (fa < 0) return;
      const int fb = free_[static_cast<size_t>(b)];
      if (fb >= 0)
        kff.emplace_back(fa, fb, value);
      else
        kfh.emplace_back(fa, held_index[static_cast<size_t>(b)], value);
    };
    std::vector<Coefficients> C(static_cast<size_t>(m));
    std::vector<std::array<int, 4>> var(static_cast<size_t>(m));
    for (int t = 0; t < m; ++t) {
      if (!rest.valid[static_cast<size_t>(t)]) continue;
      C[static_cast<size_t>(t)] = coefficients(rest.Vinv.row(t));
      var[static_cast<size_t>(t)] = {F(t, 0), F(t, 1), F(t, 2), fourth[static_cast<size_t>(t)]};
    }
    // E_identity = sum_t ||T_t - I||^2: row c of T_t's coordinate r is
    // x . C(:, c) with target delta_rc, so K += wI C C^T and b_r += wI C(:, r).
    for (int t = 0; t < m; ++t) {
      if (!rest.valid[static_cast<size_t>(t)]) continue;
      const Coefficients& Ct = C[static_cast<size_t>(t)];
      const auto& u = var[static_cast<size_t>(t)];
      const Eigen::Matrix4d block = o.identity_weight * Ct * Ct.transpose();
      for (int a = 0; a < 4; ++a) {
        for (int b = 0; b < 4; ++b) add(u[a], u[b], block(a, b));
        if (free_[static_cast<size_t>(u[a])] >= 0)
          b_.row(free_[static_cast<size_t>(u[a])]) += o.identity_weight * Ct.row(a);
      }
    }
    // E_smooth = sum over adjacent (s, t) of ||T_s - T_t||^2 (every pair of
    // valid triangles on an edge, also where more than two share it).
    for (const auto& [s, t] : adjacent_triangle_pairs(F, rest.valid)) {
      Eigen::Matrix<double, 8, 3> A;
      A << C[static_cast<size_t>(s)], -C[static_cast<size_t>(t)];
      const Eigen::Matrix<double, 8, 8> block = o.smoothness_weight * A * A.transpose();
      std::array<int, 8> u;
      for (int k = 0; k < 4; ++k) u[k] = var[static_cast<size_t>(s)][k], u[k + 4] = var[static_cast<size_t>(t)][k];
      for (int a = 0; a < 8; ++a)
        for (int b = 0; b < 8; ++b) add(u[a], u[b], block(a, b));
    }
    // Every free vertex gets an explicit diagonal entry so that the
    // closest-point weights never change the pattern.
    for (int v = 0; v < n_; ++v) add(v, v, 0.0);
    K_.resize(free_count, free_count);
    K_.setFromTriplets(kff.begin(), kff.end());
    K_held_.resize(free_count, held_count);
    K_held_.setFromTriplets(kfh.begin(), kfh.end());
    b_ -= K_held_ * X_held_;
    ldlt_.analyzePattern(K_);
    // Positions of diagonal entries of the free vertices in K_'s value array.
    diagonal_.assign(static_cast<size_t>(n_), -1);
    for (int v = 0; v < n_; ++v) {
      const int f = free_[static_cast<size_t>(v)];
      if (f < 0) continue;
      for (SpMat::InnerIterator it(K_, f); it; ++it)
        if (it.row() == f) diagonal_[static_cast<size_t>(v)] = static_cast<int>(&it.valueRef() - K_.valuePtr());
    }
  }

  // Factors the system with closest-point weights `weight` (#V, already
  // scaled by 1 / e^2; 0 = no closest point); the pattern was analysed once.
  void factor(const Eigen::VectorXd& weight) {
    weight_ = weight;
    SpMat K = K_;
    for (int v = 0; v < n_; ++v)
      if (free_[static_cast<size_t>(v)] >= 0 && weight(v) != 0.0)
        K.valuePtr()[diagonal_[static_cast<size_t>(v)]] += weight(v);
    ldlt_.factorize(K);
    if (ldlt_.info() != Eigen::Success)
      throw NumericalError("correspondence: the deformation system (" + std::to_string(K.rows()) +
                           " unknowns) could not be factored");
  }

  // Vertex positions (#V x 3) minimising the energy of the last factor() with
  // closest points `C` (#V x 3, read where the weight is not 0).
  Eigen::MatrixXd solve(const Eigen::MatrixXd& C) const {
    Eigen::MatrixXd b = b_;
    for (int v = 0; v < n_; ++v) {
      const int f = free_[static_cast<size_t>(v)];
      if (f >= 0 && weight_(v) != 0.0) b.row(f) += weight_(v) * C.row(v);
    }
    const Eigen::MatrixXd x = ldlt_.solve(b);
    Eigen::MatrixXd X(n_, 3);
    for (int v = 0; v < n_; ++v) {
      const int f = free_[static_cast<size_t>(v)];
      if (f >= 0) X.row(v) = x.row(f);
    }
    int h = 0;
    for (int v : held_vertices_) X.row(v) = X_held_.row(h++);  // vertices come first among the held unknowns
    if (!X.allFinite()) throw NumericalError("correspondence: the deformation solve produced non-finite positions");
    return X;
  }

 private:
  int n_;
  std::vector<int> free_;           // unknown -> free index, -1 when held
  std::vector<int> held_vertices_;  // held vertices, increasing
  std::vector<int> diagonal_;       // vertex -> index of its diagonal in K_'s values
  Eigen::MatrixXd X_held_;
  SpMat K_, K_held_;
  Eigen::MatrixXd b_;
  Eigen::VectorXd weight_;
  Eigen::SimplicialLDLT<SpMat> ldlt_;
};

double percentile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  const size_t k = std::min(values.size() - 1, static_cast<size_t>(q * static_cast<double>(values.size() - 1) + 0.5));
  std::nth_element(values.begin(), values.begin() + static_cast<long>(k), values.end());
  return values[k];
}

std::string percent(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3g%%", value);
  return text;
}

// Centroids and unit normals of triangles `subset` of (V, F), for batched queries.
void centroid_queries(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const Eigen::MatrixXd& normals,
                      const std::vector<int>& subset, Eigen::MatrixXd& P, Eigen::MatrixXd& N) {
  const Eigen::MatrixXd C = triangle_centroids(V, F);
  P.resize(static_cast<Eigen::Index>(subset.size()), 3);
  N.resize(P.rows(), 3);
  for (Eigen::Index k = 0; k < P.rows(); ++k) {
    P.row(k) = C.row(subset[static_cast<size_t>(k)]);
    N.row(k) = normals.row(subset[static_cast<size_t>(k)]);
  }
}

// The target cut into pieces on its welded vertices.
struct TargetPieces {
  Weld weld;
  Eigen::MatrixXd V;      // welded positions
  Eigen::MatrixXi F;      // file triangles on welded vertices
  Eigen::VectorXd area;   // per triangle
  Eigen::VectorXi piece;  // per welded vertex
  int count = 0;
  std::vector<uint8_t> corresponded;  // per piece
  int of_triangle(Eigen::Index t) const { return piece(F(t, 0)); }
  // Non-degenerate triangles of corresponded pieces.
  std::vector<int> triangles() const {
    std::vector<int> out;
    for (int t = 0; t < F.rows(); ++t)
      if (corresponded[static_cast<size_t>(of_triangle(t))] && area(t) > 0) out.push_back(t);
    return out;
  }
};

// The fitted source: positions after the last step and which vertices were
// pulled onto the target in it.
struct Fit {
  Eigen::MatrixXd X;             // welded source vertices, target frame
  std::vector<uint8_t> matched;  // per welded vertex
  Eigen::MatrixXd closest;       // the closest points of the last step (rows of matched vertices)
};

// Step 2 (docs/method.md §1): wC = 0, then one closest-point search, factorisation
// and solve per iteration of each wC step.
Fit fit_source(const Eigen::MatrixXd& S0, const Eigen::MatrixXi& SF, const std::vector<int>& fixed,
               const Eigen::MatrixXd& fixed_positions, const ClosestPointIndex& target_index, double radius,
               double min_cos, const CorrespondenceOptions& o) {
  const RestFrames rest = compute_rest_frames(S0, SF);
  // E_closest is divided by the squared mean edge length so that the weights
  // are free of units (docs/method.md §1).
  const double edge = mean_edge_length(S0, SF);
  Deformer deformer(S0, rest, fixed, fixed_positions, o);
  const Eigen::Index n = S0.rows();
  Eigen::VectorXd weight = Eigen::VectorXd::Zero(n);
  Fit fit;
  fit.closest.setZero(n, 3);
  fit.matched.assign(static_cast<size_t>(n), 0);
  deformer.factor(weight);
  fit.X = deformer.solve(fit.closest);  // wC = 0: a smooth interpolation of the markers
  for (double wC : o.closest_weights)
    for (int it = 0; it < std::max(1, o.iterations_per_step); ++it) {
      const auto hits = target_index.closest_rows(fit.X, vertex_normals(fit.X, SF, kQuerySeams), radius, min_cos);
      for (Eigen::Index v = 0; v < n; ++v) {
        const ClosestHit& h = hits[static_cast<size_t>(v)];
        const bool match = h.found() && !(o.reject_boundary && h.on_boundary);
        fit.matched[static_cast<size_t>(v)] = match;
        weight(v) = match ? wC / (edge * edge) : 0.0;
        if (match) fit.closest.row(v) = h.point.transpose();
      }
      deformer.factor(weight);
      fit.X = deformer.solve(fit.closest);
    }
  for (int v : fixed) fit.matched[static_cast<size_t>(v)] = 0;  // markers are exact by construction
  return fit;
}

// The fit residual (CorrespondenceQuality): where the vertices matched in the
// last step landed, as their distance to the closest compatible target point,
// in % of the target's diagonal.
void fit_residual(const Fit& fit, const Eigen::MatrixXi& SF, const ClosestPointIndex& target_index, double radius,
                  double min_cos, double diagonal, CorrespondenceQuality& q) {
  const Eigen::MatrixXd& X = fit.X;
  const auto hits = target_index.closest_rows(X, vertex_normals(X, SF, kQuerySeams), radius, min_cos);
  std::vector<double> d;
  for (Eigen::Index v = 0; v < X.rows(); ++v) {
    if (!fit.matched[static_cast<size_t>(v)]) continue;
    const ClosestHit& h = hits[static_cast<size_t>(v)];
    d.push_back(100.0 * (h.found() ? h.distance : (X.row(v) - fit.closest.row(v)).norm()) / diagonal);
  }
  q.source_vertices = static_cast<int>(X.rows());
  q.fitted_vertices = static_cast<int>(d.size());
  if (!d.empty()) {
    q.residual_mean = std::accumulate(d.begin(), d.end(), 0.0) / static_cast<double>(d.size());
    q.residual_max = *std::max_element(d.begin(), d.end());
    q.residual_p95 = percentile(d, 0.95);
  }
}

// §1's rows in both directions: every candidate target triangle to the
// nearest compatible deformed-source triangle (any distance), and every
// source triangle to a compatible target triangle within `radius`; sorted by
// target, then source, without repeats, into c's row lists; q counts them.
void triangle_rows(const TargetPieces& tp, const std::vector<int>& candidates, const ClosestPointIndex& target_index,
                   const Eigen::MatrixXd& X, const Eigen::MatrixXi& SF, const std::vector<int>& source_triangles,
                   const ClosestPointIndex& source_index, double unlimited, double radius, double min_cos,
                   bool reject_boundary, double keep_rest_radius, int target_triangle_count, Correspondence& c,
                   CorrespondenceQuality& q) {
  std::vector<std::pair<int, int>> rows;  // (source, target)
  std::vector<uint8_t> kept_rest(static_cast<size_t>(target_triangle_count), 0);
  {
    Eigen::MatrixXd P, N;
    centroid_queries(tp.V, tp.F, target_index.triangle_normals(), candidates, P, N);
    const auto hits = source_index.closest_rows(P, N, unlimited, min_cos);
    for (size_t k = 0; k < hits.size(); ++k) {
      if (!hits[k].found()) continue;
      if (keep_rest_radius > 0 && hits[k].distance > keep_rest_radius) {
        rows.emplace_back(Correspondence::kKeepRest, candidates[k]);
        kept_rest[static_cast<size_t>(candidates[k])] = 1;
      } else {
        rows.emplace_back(hits[k].triangle, candidates[k]);
      }
    }
  }
  {
    Eigen::MatrixXd P, N;
    centroid_queries(X, SF, source_index.triangle_normals(), source_triangles, P, N);
    const auto hits = target_index.closest_rows(P, N, radius, min_cos);
    for (size_t k = 0; k < hits.size(); ++k)
      if (hits[k].found() && !(reject_boundary && hits[k].on_boundary) &&
          !kept_rest[static_cast<size_t>(hits[k].triangle)])
        rows.emplace_back(source_triangles[k], hits[k].triangle);
  }
  std::sort(rows.begin(), rows.end(), [](const auto& a, const auto& b) {
    return a.second != b.second ? a.second < b.second : a.first < b.first;
  });
  rows.erase(std::unique(rows.begin(), rows.end()), rows.end());
  c.source_triangle.resize(static_cast<Eigen::Index>(rows.size()));
  c.target_triangle.resize(c.source_triangle.size());
  std::vector<uint8_t> matched(static_cast<size_t>(target_triangle_count), 0);
  for (size_t p = 0; p < rows.size(); ++p) {
    c.source_triangle(static_cast<Eigen::Index>(p)) = rows[p].first;
    c.target_triangle(static_cast<Eigen::Index>(p)) = rows[p].second;
    matched[static_cast<size_t>(rows[p].second)] = 1;
  }
  q.rows = static_cast<int>(rows.size());
  q.kept_rest_triangles = static_cast<int>(std::count(kept_rest.begin(), kept_rest.end(), 1));
  q.matched_triangles = static_cast<int>(std::count(matched.begin(), matched.end(), 1));
}

// §1's source point of every target vertex of a corresponded piece: the
// nearest compatible deformed-source point, as a source triangle's corners
// and barycentric weights (zero weights elsewhere).
void vertex_sources(const TargetPieces& tp, const std::vector<int>& candidates, const ClosestPointIndex& source_index,
                    const Eigen::MatrixXi& source_F, Eigen::Index target_vertex_count, double unlimited, double min_cos,
                    Correspondence& c) {
  Eigen::MatrixXi candidate_F(static_cast<Eigen::Index>(candidates.size()), 3);
  for (size_t k = 0; k < candidates.size(); ++k)
    candidate_F.row(static_cast<Eigen::Index>(k)) = tp.F.row(candidates[k]);
  const Eigen::MatrixXd TN = vertex_normals(tp.V, candidate_F, kQuerySeams);
  const Eigen::Index tv = target_vertex_count;
  Eigen::MatrixXd P(tv, 3), N(tv, 3);
  for (Eigen::Index v = 0; v < tv; ++v) {
    P.row(v) = tp.V.row(tp.weld.to_welded(v));
    N.row(v) = TN.row(tp.weld.to_welded(v));
  }
  const auto hits = source_index.closest_rows(P, N, unlimited, min_cos);
  c.vertex_source.setZero(tv, 3);
  c.vertex_weight.setZero(tv, 3);
  for (Eigen::Index v = 0; v < tv; ++v) {
    const ClosestHit& h = hits[static_cast<size_t>(v)];
    if (!tp.corresponded[static_cast<size_t>(tp.piece(tp.weld.to_welded(v)))] || !h.found()) continue;
    for (int k = 0; k < 3; ++k) {
      c.vertex_source(v, k) = source_F(h.triangle, k);
      c.vertex_weight(v, k) = h.barycentric(k);
    }
  }
}

// Refuses markers that name other vertices than they were made for: half of
// them beyond kRenumberedMarkerMedian after the alignment and after every fit
// to three of them (so that one swapped pair, which skews a least-squares fit
// of a dozen markers, is a warning, not this). Fitting on would move the wrong
// vertices, silently: the mark of a mesh exported again with its vertices
// split or reordered since the markers were made.
void check_markers_fit(const Eigen::MatrixXd& source_V, const Eigen::MatrixXd& target_V,
                       const std::vector<Marker>& markers, const SimilarityFit& similarity, double diagonal,
                       const std::string& markers_path) {
  const auto n = static_cast<Eigen::Index>(markers.size());
  const auto median_percent = [&](const Eigen::VectorXd& residual) {
    std::vector<double> r(residual.data(), residual.data() + residual.size());
    std::nth_element(r.begin(), r.begin() + static_cast<long>(r.size() / 2), r.end());
    return 100.0 * r[r.size() / 2] / diagonal;
  };
  double median = median_percent(similarity.residual);
  if (median <= kRenumberedMarkerMedian) return;
  Eigen::MatrixXd all_from(n, 3), all_to(n, 3);
  for (Eigen::Index k = 0; k < n; ++k) {
    all_from.row(k) = source_V.row(markers[static_cast<size_t>(k)].source_vertex);
    all_to.row(k) = target_V.row(markers[static_cast<size_t>(k)].target_vertex);
  }
  // The least median over fits to three markers at a time (every triple of a
  // small set, else 4,096 drawn with a fixed seed): a fit that the good half
  // agrees on exists unless the markers are mostly wrong, however far one
  // swapped pair pulls the least-squares fit of all of them.
  const long triples = static_cast<long>(n) * (n - 1) * (n - 2) / 6;
  const long tries = std::min<long>(triples, 4096);
  std::uint64_t state = 0x9E3779B97F4A7C15ull;
  const auto draw = [&](Eigen::Index bound) {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<Eigen::Index>((state >> 33) % static_cast<std::uint64_t>(bound));
  };
  Eigen::MatrixXd from(3, 3), to(3, 3);
  long tried = 0;
  const auto try_triple = [&](Eigen::Index a, Eigen::Index b, Eigen::Index c) {
    ++tried;
    for (const auto& [row, k] : {std::pair{0, a}, std::pair{1, b}, std::pair{2, c}}) {
      from.row(row) = all_from.row(k);
      to.row(row) = all_to.row(k);
    }
    try {
      const Similarity fit = fit_similarity(from, to, markers_path).transform;
      median = std::min(median, median_percent((fit.apply(all_from) - all_to).rowwise().norm()));
    } catch (const InputError&) {
      // Three markers on a line fix no rotation: not a candidate.
    }
  };
  if (triples <= tries) {
    for (Eigen::Index a = 0; a < n && median > kRenumberedMarkerMedian; ++a)
      for (Eigen::Index b = a + 1; b < n && median > kRenumberedMarkerMedian; ++b)
        for (Eigen::Index c = b + 1; c < n && median > kRenumberedMarkerMedian; ++c) try_triple(a, b, c);
  } else {
    while (tried < tries && median > kRenumberedMarkerMedian) {
      const Eigen::Index a = draw(n), b = draw(n), c = draw(n);
      if (a != b && b != c && a != c) try_triple(a, b, c);
    }
  }
  if (median > kRenumberedMarkerMedian)
    throw InputError(markers_path + ": the markers do not fit these meshes: after the best alignment half of them " +
                     "are more than " + percent(median) + " of the target's diagonal from their partners (good " +
                     "markers are within a few %); a mesh whose vertices were renumbered since the markers were " +
                     "made (an export that split vertices) needs its own markers (keysmith markers)");
}

// Warnings where the fit is poor, into q.warnings.
void add_quality_warnings(CorrespondenceQuality& q, const SimilarityFit& similarity, const std::vector<Marker>& markers,
                          const std::string& markers_path) {
  if (q.matched_share() < 1.0)
    q.warnings.push_back(std::to_string(q.corresponded_triangles - q.matched_triangles) +
                         " target triangles of the corresponded pieces found no source triangle with a compatible "
                         "normal: they take no gradient");
  if (q.residual_mean > 0.1)
    q.warnings.push_back("fit residual mean " + percent(q.residual_mean) +
                         " of the target diagonal is high: the source cannot follow the target's shape there, or "
                         "markers are off");
  if (q.fitted_vertices < q.source_vertices / 10)
    q.warnings.push_back("only " + std::to_string(q.fitted_vertices) + " of " + std::to_string(q.source_vertices) +
                         " source vertices reached the target surface: check the markers");
  // 10% of the diagonal: beyond any shape difference of two faces under a
  // similarity (a chibi's huge eyes stay below it), so a swapped or mistyped pair.
  if (q.marker_max > 10.0) {
    Eigen::Index worst = 0;
    similarity.residual.maxCoeff(&worst);
    const Marker& m = markers[static_cast<size_t>(worst)];
    q.warnings.push_back(markers_path + ": marker " + (m.label.empty() ? "" : "'" + m.label + "' ") + "(line " +
                         std::to_string(m.line) + ") is " + percent(q.marker_max) +
                         " of the target diagonal from its partner after the alignment: check that pair");
  }
}

}  // namespace

CorrespondenceSolve solve_correspondence(const Mesh& source, const Mesh& target, const std::vector<Marker>& markers,
                                         const std::string& markers_path, const CorrespondenceOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  CorrespondenceSolve out;
  CorrespondenceQuality& q = out.quality;
  Correspondence& c = out.correspondence;
  const double diagonal = principal_diagonal(target.V);
  const double min_cos = std::cos(o.max_normal_angle * std::numbers::pi / 180.0);
  const double radius = o.max_distance * diagonal;

  // 1. Alignment.
  const SimilarityFit similarity = fit_marker_similarity(source.V, target.V, markers, markers_path);
  c.kind = "markers (" + std::to_string(markers.size()) + " pairs from " + markers_path + ")";
  c.scale = similarity.transform.scale;
  c.rotation = similarity.transform.rotation;
  c.translation = similarity.transform.translation;
  q.markers = static_cast<int>(markers.size());
  q.scale = c.scale;
  q.rotation_degrees = similarity.rotation_degrees;
  q.marker_mean = 100.0 * similarity.residual.mean() / diagonal;
  q.marker_max = 100.0 * similarity.residual.maxCoeff() / diagonal;
  check_markers_fit(source.V, target.V, markers, similarity, diagonal, markers_path);

  // Seam copies are welded on both sides (exact coincidence in the neutral),
  // so that a UV seam neither tears the deformed source nor splits a target piece.
  const Weld sw = weld_coincident_vertices(source.V, {}, 0.0);
  const Eigen::MatrixXi SF = sw.to_welded_faces(source.F);
  const Eigen::MatrixXd S0 = similarity.transform.apply(sw.to_welded_positions(source.V));
  TargetPieces tp;
  tp.weld = weld_coincident_vertices(target.V, {}, 0.0);
  tp.V = tp.weld.to_welded_positions(target.V);
  tp.F = tp.weld.to_welded_faces(target.F);
  tp.area = triangle_areas(tp.V, tp.F);
  const ConnectedPieces pieces = connected_pieces(tp.F, tp.weld.welded_count());
  tp.piece = pieces.piece;
  tp.count = pieces.count;
  // Parts: the pieces a marker lands on are the fit's only closest-point candidates.
  tp.corresponded.assign(static_cast<size_t>(tp.count), 0);
  for (const Marker& m : markers)
    tp.corresponded[static_cast<size_t>(tp.piece(tp.weld.to_welded(m.target_vertex)))] = 1;
  const ClosestPointIndex marked_index(tp.V, tp.F, tp.triangles());

  // 2. Deformation of the aligned source onto the marked pieces.
  std::vector<int> fixed;
  Eigen::MatrixXd fixed_positions(static_cast<Eigen::Index>(markers.size()), 3);
  std::unordered_map<int, size_t> seen;
  for (size_t k = 0; k < markers.size(); ++k) {
    const int v = sw.to_welded(markers[k].source_vertex);
    if (auto [it, fresh] = seen.emplace(v, k); !fresh)
      throw InputError(markers_path + ": markers '" + markers[it->second].label + "' and '" + markers[k].label +
                       "' use source vertices " + std::to_string(markers[it->second].source_vertex) + " and " +
                       std::to_string(markers[k].source_vertex) + ", which are the same point");
    fixed.push_back(v);
    fixed_positions.row(static_cast<Eigen::Index>(k)) = target.V.row(markers[k].target_vertex);
  }
  const Fit fit = fit_source(S0, SF, fixed, fixed_positions, marked_index, radius, min_cos, o);
  const Eigen::MatrixXd& X = fit.X;
  out.deformed_source = sw.to_file_positions(X);

  fit_residual(fit, SF, marked_index, radius, min_cos, diagonal, q);

  // The deformed source, and the part of it that landed on the target.
  const RestFrames source_rest = compute_rest_frames(S0, SF), deformed_rest = compute_rest_frames(X, SF);
  std::vector<int> source_triangles, landed_triangles;
  for (int t = 0; t < SF.rows(); ++t) {
    if (!deformed_rest.valid[static_cast<size_t>(t)] || !source_rest.valid[static_cast<size_t>(t)]) continue;
    source_triangles.push_back(t);
    bool landed = true;
    for (int k = 0; k < 3; ++k) landed = landed && (fit.matched[static_cast<size_t>(SF(t, k))] || seen.count(SF(t, k)));
    if (landed) landed_triangles.push_back(t);
  }
  const ClosestPointIndex source_index(X, SF, source_triangles);

  // Optionally, parts without a marker that the landed source covers (see
  // CorrespondenceOptions::correspond_covered_pieces).
  if (o.correspond_covered_pieces) {
    const ClosestPointIndex landed_index(X, SF, landed_triangles);
    std::vector<int> loose;
    for (int t = 0; t < tp.F.rows(); ++t)
      if (!tp.corresponded[static_cast<size_t>(tp.of_triangle(t))]) loose.push_back(t);
    Eigen::MatrixXd P, N;
    centroid_queries(tp.V, tp.F, marked_index.triangle_normals(), loose, P, N);
    const auto hits = landed_index.closest_rows(P, N, radius, min_cos);
    std::vector<double> area(static_cast<size_t>(tp.count), 0.0), covered(area.size(), 0.0);
    for (size_t k = 0; k < loose.size(); ++k) {
      const int p = tp.of_triangle(loose[k]);
      const double a = tp.area(loose[k]);
      area[static_cast<size_t>(p)] += a;
      if (hits[k].found()) covered[static_cast<size_t>(p)] += a;
    }
    for (int p = 0; p < tp.count; ++p)
      if (area[static_cast<size_t>(p)] > 0 &&
          covered[static_cast<size_t>(p)] >= o.piece_coverage * area[static_cast<size_t>(p)])
        tp.corresponded[static_cast<size_t>(p)] = 1;
  }
  q.target_pieces = tp.count;
  q.corresponded_pieces = static_cast<int>(std::count(tp.corresponded.begin(), tp.corresponded.end(), 1));
  const std::vector<int> candidates = tp.triangles();
  q.target_triangles = static_cast<int>(target.F.rows());
  q.corresponded_triangles = static_cast<int>(candidates.size());
  const ClosestPointIndex target_index(tp.V, tp.F, candidates);

  // 3. Triangle rows in both directions.
  const double unlimited = 10.0 * (diagonal + principal_diagonal(X));
  triangle_rows(tp, candidates, target_index, X, SF, source_triangles, source_index, unlimited, radius, min_cos,
                o.reject_boundary, o.keep_rest_distance * diagonal, static_cast<int>(target.F.rows()), c, q);

  // 4. The source point of every target vertex of a corresponded piece.
  vertex_sources(tp, candidates, source_index, source.F, target.V.rows(), unlimited, min_cos, c);

  // Warnings where the fit is poor.
  add_quality_warnings(q, similarity, markers, markers_path);
  q.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

std::vector<std::string> quality_notes(const CorrespondenceQuality& q) {
  std::vector<std::string> notes;
  char line[400];
  std::snprintf(line, sizeof line,
                "correspondence: %d markers, similarity scale %.6g, rotation %.3g deg, marker misfit after it mean "
                "%s max %s of the target diagonal",
                q.markers, q.scale, q.rotation_degrees, percent(q.marker_mean).c_str(), percent(q.marker_max).c_str());
  notes.push_back(line);
  std::snprintf(line, sizeof line,
                "correspondence: fit residual mean %s, p95 %s, max %s of the target diagonal over the %d of %d "
                "source vertices that reached the target",
                percent(q.residual_mean).c_str(), percent(q.residual_p95).c_str(), percent(q.residual_max).c_str(),
                q.fitted_vertices, q.source_vertices);
  notes.push_back(line);
  std::snprintf(line, sizeof line,
                "correspondence: %d of %d target triangles matched (%.4g%% of the corresponded pieces), %d rows",
                q.matched_triangles, q.corresponded_triangles, 100.0 * q.matched_share(), q.rows);
  notes.push_back(line);
  if (q.kept_rest_triangles > 0)
    notes.push_back("correspondence: " + std::to_string(q.kept_rest_triangles) +
                    " target triangles lie far from the source's surface and keep their rest shape, bending with "
                    "their neighbours");
  if (q.corresponded_pieces < q.target_pieces)
    notes.push_back("correspondence: " + std::to_string(q.target_pieces - q.corresponded_pieces) + " of " +
                    std::to_string(q.target_pieces) + " target pieces (" +
                    std::to_string(q.target_triangles - q.corresponded_triangles) +
                    " triangles) carry no marker and stay at rest");
  for (const std::string& w : q.warnings) notes.push_back("warning: correspondence: " + w);
  return notes;
}

}  // namespace keysmith
