#include "host/method/mirror.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>

#include "host/core/closest_point.h"
#include "host/core/errors.h"
#include "host/core/mesh.h"
#include "host/core/mesh_ops.h"

namespace keysmith {

namespace {

// Images are searched within this fraction of the diagonal, on triangles whose
// normal is within 90 degrees of the reflected vertex normal, so an upper lid
// does not find the back of the lower one.
constexpr double kSearchRadius = 0.1;
// The final map searches this fraction of the diagonal (or four times the
// fit's typical residual) first.
constexpr double kNearRadius = 1e-4;
// The plane is fitted on at most this many vertices (evenly spaced in the
// file's order); the final map covers every vertex.
constexpr int kFitSamples = 4000;
// Every start takes a few iterations; only the best one is refined further
// (the full head's six starts to convergence cost seconds).
constexpr int kStartIterations = 4;
constexpr int kMaxIterations = 30;

struct Plane {
  Eigen::Vector3d n = Eigen::Vector3d::UnitX();
  double d = 0;
  Eigen::Vector3d reflect(const Eigen::Vector3d& p) const { return p - 2.0 * (n.dot(p) - d) * n; }
};

Eigen::MatrixXd reflect_rows(const Plane& plane, const Eigen::MatrixXd& P, bool directions) {
  Eigen::MatrixXd out(P.rows(), 3);
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const Eigen::Vector3d p = P.row(i).transpose();
    out.row(i) = (directions ? p - 2.0 * plane.n.dot(p) * plane.n : plane.reflect(p)).transpose();
  }
  return out;
}

double median(std::vector<double> x) {
  if (x.empty()) return 0.0;
  const auto mid = x.begin() + static_cast<long>(x.size() / 2);
  std::nth_element(x.begin(), mid, x.end());
  return *mid;
}

struct Fit {
  Plane plane;
  double score = std::numeric_limits<double>::infinity();  // median residual over the samples
};

// Refines one starting plane: each vertex p and the vertex q nearest to its
// reflection (the closest surface point's nearest corner) form a pair; for the
// true plane p - q is parallel to n and (p + q) / 2 lies on the plane, so n is
// the principal direction of the p - q and the offset the mean of
// n . (p + q) / 2, over the better-matched half of the pairs (an asymmetric
// feature's pairs would tilt the plane). Vertices, not surface points: a
// closest surface point slides along the surface, which turns an error in the
// offset into a tilt of the plane instead of correcting it.
Fit refine(Plane plane, const ClosestPointIndex& index, const Eigen::MatrixXd& V, const Eigen::MatrixXi& F,
           const Eigen::MatrixXd& P, const Eigen::MatrixXd& N, double diagonal, int iterations) {
  auto nearest_corner = [&](const ClosestHit& h) {
    Eigen::Index c;
    h.barycentric.maxCoeff(&c);
    return Eigen::Vector3d(V.row(F(h.triangle, static_cast<int>(c))).transpose());
  };
  Fit fit;
  for (int it = 0; it < iterations; ++it) {
    const auto hits =
        index.closest_rows(reflect_rows(plane, P, false), reflect_rows(plane, N, true), kSearchRadius * diagonal, 0.0);
    std::vector<double> residual;
    for (const ClosestHit& h : hits)
      if (h.found()) residual.push_back(h.distance);
    // A start that leaves most vertices without an image is no symmetry.
    if (static_cast<Eigen::Index>(residual.size()) < P.rows() / 2) return fit;
    // Scored by the median, so a face with one asymmetric feature (a scar, a
    // lopsided smirk sculpted into the neutral) keeps its left-right plane
    // rather than losing to a plane that fits everything a little badly.
    const double typical = median(residual);
    fit.score = typical +
                kSearchRadius * diagonal * (1.0 - static_cast<double>(residual.size()) / static_cast<double>(P.rows()));
    fit.plane = plane;
    const double keep = std::max(typical, 1e-12 * diagonal);
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    for (Eigen::Index i = 0; i < P.rows(); ++i) {
      const ClosestHit& h = hits[static_cast<size_t>(i)];
      if (!h.found() || h.distance > keep) continue;
      const Eigen::Vector3d e = P.row(i).transpose() - nearest_corner(h);
      A += e * e.transpose();
    }
    // Every kept pair on the plane itself: nothing says which way n points.
    if (!(A.trace() > 1e-24 * diagonal * diagonal)) break;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(A);
    Eigen::Vector3d n = eig.eigenvectors().col(2);
    if (n.dot(plane.n) < 0) n = -n;
    double offset = 0;
    int count = 0;
    for (Eigen::Index i = 0; i < P.rows(); ++i) {
      const ClosestHit& h = hits[static_cast<size_t>(i)];
      if (!h.found() || h.distance > keep) continue;
      offset += n.dot(P.row(i).transpose() + nearest_corner(h)) / 2.0;
      ++count;
    }
    const Plane next{n, offset / std::max(count, 1)};
    const bool settled = (next.n - plane.n).norm() < 1e-12 && std::abs(next.d - plane.d) < 1e-12 * diagonal;
    plane = next;
    if (settled) break;
  }
  return fit;
}

}  // namespace

Eigen::Matrix3d MirrorMap::reflection() const {
  return Eigen::Matrix3d::Identity() - 2.0 * normal * normal.transpose();
}

Eigen::MatrixXd MirrorMap::mirror_displacement(const Eigen::MatrixXd& D, const Eigen::MatrixXi& F) const {
  const Eigen::Matrix3d R = reflection();
  Eigen::MatrixXd out(D.rows(), 3);
  for (Eigen::Index v = 0; v < D.rows(); ++v) {
    const int t = triangle[static_cast<size_t>(v)];
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    for (int c = 0; c < 3; ++c) d += barycentric(v, c) * D.row(F(t, c)).transpose();
    out.row(v) = (R * d).transpose();
  }
  return out;
}

MirrorMap find_mirror_map(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F) {
  if (V.rows() == 0 || F.rows() == 0) throw NumericalError("mirror map: the mesh is empty");
  const double diagonal = principal_diagonal(V);
  const ClosestPointIndex index(V, F);
  // Seams::separate keeps the fitted map as it was: shared normals differ at seam copies (240 of Godette's vertices).
  const Eigen::MatrixXd normals = vertex_normals(V, F, Seams::separate);

  const Eigen::Index step = std::max<Eigen::Index>(1, V.rows() / kFitSamples);
  const Eigen::Index samples = (V.rows() + step - 1) / step;
  Eigen::MatrixXd P(samples, 3), N(samples, 3);
  for (Eigen::Index s = 0; s < samples; ++s) P.row(s) = V.row(s * step), N.row(s) = normals.row(s * step);

  // Starts: the principal axes of the vertices and the coordinate axes (a
  // modelled face is usually symmetric across x = 0), through the centroid.
  const Eigen::Vector3d centroid = V.colwise().mean().transpose();
  const Eigen::Matrix3d axes = principal_axes(V);
  std::vector<Eigen::Vector3d> starts = {axes.col(0),  axes.col(1), axes.col(2), Eigen::Vector3d::UnitX(),
                                         Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ()};
  Fit best;
  std::vector<Eigen::Vector3d> tried;
  for (const Eigen::Vector3d& n : starts) {
    // A start along one already tried (a principal axis on a coordinate axis,
    // as on a mesh modelled symmetric across x = 0) is the same start.
    if (std::any_of(tried.begin(), tried.end(), [&](const Eigen::Vector3d& t) { return std::abs(t.dot(n)) == 1.0; }))
      continue;
    tried.push_back(n);
    const Fit fit = refine({n, n.dot(centroid)}, index, V, F, P, N, diagonal, kStartIterations);
    if (fit.score < best.score) best = fit;
    // An exact fit (every sampled reflection lands on the surface: a mesh
    // modelled symmetric) cannot be beaten, as scores are never negative and
    // a later start must score lower: the remaining starts are skipped. On
    // ICT's full head that is 17 of the 21 fitting passes.
    if (best.score == 0.0) break;
  }
  if (std::isfinite(best.score)) {
    const Fit refined = refine(best.plane, index, V, F, P, N, diagonal, kMaxIterations);
    if (refined.score <= best.score) best = refined;
  }
  if (!std::isfinite(best.score)) best.plane = {Eigen::Vector3d::UnitX(), centroid.x()};

  MirrorMap map;
  map.normal = best.plane.n;
  map.offset = best.plane.d;
  // Report the normal with its largest component positive (+X for a face
  // modelled along x), whichever start found it.
  Eigen::Index axis;
  map.normal.cwiseAbs().maxCoeff(&axis);
  if (map.normal(axis) < 0) map.normal = -map.normal, map.offset = -map.offset;
  const Plane plane{map.normal, map.offset};

  // Each vertex's image: first within a small ball (of a symmetric mesh most
  // images lie within the fit's typical residual, and a small ball prunes most
  // of the traversal), then within the full radius for the vertices with none
  // in it. The closest compatible point is the same either way.
  const Eigen::MatrixXd images = reflect_rows(plane, V, false), image_normals = reflect_rows(plane, normals, true);
  const double near = std::min(std::max(4.0 * best.score, kNearRadius * diagonal), kSearchRadius * diagonal);
  auto hits = index.closest_rows(images, image_normals, near, 0.0);
  std::vector<Eigen::Index> far;
  for (Eigen::Index v = 0; v < V.rows(); ++v)
    if (!hits[static_cast<size_t>(v)].found()) far.push_back(v);
  if (!far.empty() && near < kSearchRadius * diagonal) {
    Eigen::MatrixXd far_images(static_cast<Eigen::Index>(far.size()), 3), far_normals(far_images.rows(), 3);
    for (size_t k = 0; k < far.size(); ++k) {
      far_images.row(static_cast<Eigen::Index>(k)) = images.row(far[k]);
      far_normals.row(static_cast<Eigen::Index>(k)) = image_normals.row(far[k]);
    }
    const auto wide = index.closest_rows(far_images, far_normals, kSearchRadius * diagonal, 0.0);
    for (size_t k = 0; k < far.size(); ++k) hits[static_cast<size_t>(far[k])] = wide[k];
  }
  map.triangle.resize(static_cast<size_t>(V.rows()));
  map.barycentric.resize(V.rows(), 3);
  map.residual.resize(V.rows());
  for (Eigen::Index v = 0; v < V.rows(); ++v) {
    ClosestHit h = hits[static_cast<size_t>(v)];
    // No compatible image nearby (a rim, a part with no partner): the nearest
    // point of any orientation, so every vertex has an image and a residual.
    if (!h.found()) h = index.closest(plane.reflect(V.row(v).transpose()), Eigen::Vector3d::Zero(), 2 * diagonal, -2);
    map.triangle[static_cast<size_t>(v)] = h.triangle;
    map.barycentric.row(v) = h.barycentric.transpose();
    map.residual(v) = h.distance / diagonal;
  }
  std::vector<double> sorted(map.residual.data(), map.residual.data() + map.residual.size());
  std::sort(sorted.begin(), sorted.end());
  map.residual_mean = map.residual.mean();
  map.residual_p95 = sorted[std::min(sorted.size() - 1,
                                     static_cast<size_t>(std::ceil(0.95 * static_cast<double>(sorted.size()))) - 1)];
  map.residual_max = sorted.back();
  return map;
}

}  // namespace keysmith
