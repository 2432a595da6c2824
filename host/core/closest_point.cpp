#include "host/core/closest_point.h"

#include <embree3/rtcore.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <unordered_map>
#include <vector>

#include "compute/math/parallel_for.h"
#include "host/core/embree_scene.h"
#include "host/core/mesh.h"
#include "host/core/mesh_ops.h"

namespace keysmith {

struct ClosestPointIndex::Impl {
  Eigen::MatrixXd V;
  Eigen::MatrixXi F;
  Eigen::MatrixXd normal;                // #F x 3
  std::vector<int> triangles;            // Embree primitive -> mesh triangle
  std::vector<uint8_t> boundary_edge;    // 3 per primitive: edge (corner c, corner c+1) is open
  std::vector<uint8_t> boundary_vertex;  // #V
  std::optional<EmbreeScene> embree;     // made last, once the subset is known
  // Distances within `tie` of the nearest are ties, decided by the lowest
  // triangle index; `slack` widens Embree's float culling radius. Both scale
  // with the mesh's size and distance from the origin (see the constructor).
  double tie = 0, slack = 0;
  ClosestHit query(const Eigen::Vector3d& p, const Eigen::Vector3d& n, double radius, double min_cos) const;
};

namespace {

// A query collects every compatible point within the tie tolerance of the
// nearest found so far; the nearest decides the set, the lowest triangle
// index the winner. Ties are common (a point nearest to an edge or corner
// that several triangles share), and without a rule that ignores rounding,
// which of them wins would depend on where the mesh stands: a moved or
// turned character would get other correspondence rows.
struct Candidate {
  ClosestHit hit;
  int primitive = -1;
};

struct Query {
  const ClosestPointIndex::Impl* index;
  Eigen::Vector3d p, n;
  bool test_normal;
  double min_cos;
  double radius;                           // no point at or beyond it
  double nearest;                          // the nearest distance found so far (radius at first)
  std::vector<Candidate>& near;            // within tie of `nearest` when found (the thread's scratch)
};

bool visit(RTCPointQueryFunctionArguments* args) {
  auto* q = static_cast<Query*>(args->userPtr);
  const auto* ix = q->index;
  const int t = ix->triangles[args->primID];
  if (q->test_normal && !(ix->normal.row(t).dot(q->n) > q->min_cos)) return false;
  const Eigen::Vector3d a = ix->V.row(ix->F(t, 0)), b = ix->V.row(ix->F(t, 1)), c = ix->V.row(ix->F(t, 2));
  const Eigen::Vector3d w = closest_on_triangle(q->p, a, b, c);
  const Eigen::Vector3d x = w(0) * a + w(1) * b + w(2) * c;
  const double d = (x - q->p).norm();
  if (!(d < q->radius) || !(d <= q->nearest + ix->tie)) return false;
  Candidate found;
  found.hit.triangle = t;
  found.hit.point = x;
  found.hit.barycentric = w;
  found.hit.distance = d;
  found.primitive = static_cast<int>(args->primID);
  q->near.push_back(found);
  if (d < q->nearest) {
    q->nearest = d;
    // Float culling: the query sphere, widened by the slack, still reaches
    // every triangle whose exact distance ties.
    args->query->radius =
        std::nextafter(static_cast<float>(d + ix->tie + ix->slack), std::numeric_limits<float>::infinity());
    return true;
  }
  return false;
}

}  // namespace

Eigen::Vector3d closest_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                    const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {1, 0, 0};
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {0, 1, 0};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return {1 - v, v, 0};
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {0, 0, 1};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return {1 - w, 0, w};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {0, 1 - w, w};
  }
  const double denom = va + vb + vc;
  if (!(denom > 0)) return {1, 0, 0};  // a degenerate triangle: its corner a
  const double v = vb / denom, w = vc / denom;
  return {1 - v - w, v, w};
}

ClosestPointIndex::ClosestPointIndex(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F,
                                     const std::vector<int>& triangles)
    : impl_(std::make_unique<Impl>()) {
  Impl& ix = *impl_;
  ix.V = V;
  ix.F = F;
  ix.normal.setZero(F.rows(), 3);
  for (Eigen::Index t = 0; t < F.rows(); ++t) {
    const Eigen::Vector3d a = V.row(F(t, 0)), b = V.row(F(t, 1)), c = V.row(F(t, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() > 0) ix.normal.row(t) = n.normalized().transpose();
  }
  if (triangles.empty())
    for (int t = 0; t < F.rows(); ++t) ix.triangles.push_back(t);
  else
    ix.triangles = triangles;

  // Open edges of the subset: used by exactly one of its triangles.
  std::unordered_map<uint64_t, int> edge_uses;
  for (int t : ix.triangles)
    for (int c = 0; c < 3; ++c) ++edge_uses[undirected_edge_key(F(t, c), F(t, (c + 1) % 3))];
  ix.boundary_edge.assign(3 * ix.triangles.size(), 0);
  ix.boundary_vertex.assign(static_cast<size_t>(V.rows()), 0);
  for (size_t p = 0; p < ix.triangles.size(); ++p) {
    const int t = ix.triangles[p];
    for (int c = 0; c < 3; ++c) {
      const int a = F(t, c), b = F(t, (c + 1) % 3);
      if (edge_uses[undirected_edge_key(a, b)] == 1) {
        ix.boundary_edge[3 * p + static_cast<size_t>(c)] = 1;
        ix.boundary_vertex[static_cast<size_t>(a)] = ix.boundary_vertex[static_cast<size_t>(b)] = 1;
      }
    }
  }

  // Exact ties differ by double rounding, about 1e-16 of the coordinates'
  // magnitude; Embree's float copy of the mesh is off by up to 6e-8 of it.
  // 1e-9 and 1e-6 of the size plus the distance from the origin stand far
  // above each and far below any distance that tells two surfaces apart.
  const double magnitude = V.rows() > 0 ? bounding_box_diagonal(V) + V.cwiseAbs().maxCoeff() : 0.0;
  ix.tie = 1e-9 * magnitude;
  ix.slack = 1e-6 * magnitude;
  ix.embree.emplace("closest-point index", "verbose=0");
  ix.embree->add_triangles(V, F, ix.triangles);
  ix.embree->commit();
}

ClosestPointIndex::~ClosestPointIndex() = default;

const Eigen::MatrixXd& ClosestPointIndex::triangle_normals() const { return impl_->normal; }

ClosestHit ClosestPointIndex::Impl::query(const Eigen::Vector3d& p, const Eigen::Vector3d& n, double radius,
                                          double min_cos) const {
  static thread_local std::vector<Candidate> scratch;
  scratch.clear();
  Query q{this, p, n, n.squaredNorm() > 0, min_cos, radius, radius, scratch};
  if (triangles.empty()) return ClosestHit{};
  RTCPointQuery query;
  query.x = static_cast<float>(p(0));
  query.y = static_cast<float>(p(1));
  query.z = static_cast<float>(p(2));
  query.time = 0.f;
  // Widened so that float rounding never drops a point at exactly `radius`.
  query.radius = std::nextafter(static_cast<float>(radius + slack), std::numeric_limits<float>::infinity());
  RTCPointQueryContext context;
  rtcInitPointQueryContext(&context);
  rtcPointQuery(embree->scene(), &query, &context, visit, &q);
  const Candidate* winner = nullptr;
  for (const Candidate& c : q.near)
    if (c.hit.distance <= q.nearest + tie && (!winner || c.hit.triangle < winner->hit.triangle)) winner = &c;
  if (!winner) return ClosestHit{};
  ClosestHit best = winner->hit;
  // On the boundary: the point sits on an open edge (its opposite corner's
  // weight is 0) or on a corner that is a boundary vertex.
  const Eigen::Vector3d& w = best.barycentric;
  const int t = best.triangle;
  for (int c = 0; c < 3; ++c) {
    const int opposite = (c + 2) % 3;  // edge (c, c+1) has weight 0 at corner c+2
    if (w(opposite) == 0.0 && boundary_edge[3 * static_cast<size_t>(winner->primitive) + static_cast<size_t>(c)])
      best.on_boundary = true;
    if (w(c) == 1.0 && boundary_vertex[static_cast<size_t>(F(t, c))]) best.on_boundary = true;
  }
  return best;
}

ClosestHit ClosestPointIndex::closest(const Eigen::Vector3d& p, const Eigen::Vector3d& normal, double radius,
                                      double min_cos) const {
  const ClosestHit hit = impl_->query(p, normal, radius, min_cos);
  impl_->embree->check("point query");
  return hit;
}

std::vector<ClosestHit> ClosestPointIndex::closest_rows(const Eigen::MatrixXd& P, const Eigen::MatrixXd& N,
                                                        double radius, double min_cos) const {
  std::vector<ClosestHit> hits(static_cast<size_t>(P.rows()));
  parallel_for(
      P.rows(),
      [&](long i) {
        hits[static_cast<size_t>(i)] = impl_->query(P.row(i).transpose(), N.row(i).transpose(), radius, min_cos);
      },
      64);
  impl_->embree->check("point queries");
  return hits;
}

}  // namespace keysmith
