#include "host/method/correspondence/auto_markers.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "host/core/errors.h"
#include "host/core/mesh_ops.h"

namespace keysmith {
namespace {

// The vertices that move at least `share` of an expression's largest
// displacement and are connected (through such vertices) to the one that moves
// most: one feature, even where a shape also moves a little elsewhere.
// Empty when nothing moves more than `min_motion` (absolute).
std::vector<int> moving_region(const Eigen::MatrixXi& F, const Eigen::MatrixXd& D, double share, double min_motion) {
  const Eigen::VectorXd m = D.rowwise().norm();
  Eigen::Index top = 0;
  const double peak = m.size() ? m.maxCoeff(&top) : 0.0;
  if (!(peak > min_motion)) return {};
  std::vector<std::vector<int>> next(static_cast<size_t>(m.size()));
  for (Eigen::Index t = 0; t < F.rows(); ++t)
    for (int c = 0; c < 3; ++c)
      next[static_cast<size_t>(F(t, c))].push_back(F(t, (c + 1) % 3)),
          next[static_cast<size_t>(F(t, (c + 1) % 3))].push_back(F(t, c));
  std::vector<uint8_t> seen(static_cast<size_t>(m.size()), 0);
  std::vector<int> region = {static_cast<int>(top)};
  seen[static_cast<size_t>(top)] = 1;
  for (size_t k = 0; k < region.size(); ++k)
    for (int w : next[static_cast<size_t>(region[k])])
      if (!seen[static_cast<size_t>(w)] && m(w) >= share * peak) seen[static_cast<size_t>(w)] = 1, region.push_back(w);
  return region;
}

// Where an expression moves most (see the header, step 1); -1 when it does
// not move more than `min_motion` (absolute).
int expression_peak(const Eigen::MatrixXd& V0, const Eigen::MatrixXi& F, const Eigen::MatrixXd& D, double share,
                    double min_motion) {
  const std::vector<int> region = moving_region(F, D, share, min_motion);
  if (region.empty()) return -1;
  const Eigen::VectorXd m = D.rowwise().norm();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double total = 0;
  for (int v : region) centroid += m(v) * V0.row(v).transpose(), total += m(v);
  centroid /= total;
  int best = region.front();
  for (int v : region)
    if ((V0.row(v).transpose() - centroid).squaredNorm() < (V0.row(best).transpose() - centroid).squaredNorm())
      best = v;
  return best;
}

std::string short_number(double x) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3g", x);
  return text;
}

Eigen::MatrixXd displacement(const BlendshapeSet& set, const std::vector<std::string>& parts) {
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(set.vertex_count(), 3);
  for (const std::string& name : parts) D += set.shapes[static_cast<size_t>(set.find(name))] - set.neutral.V;
  return D;
}

// Which part of the face a cue moves, from its (source) name.
struct CueKind {
  int side = 0;        // +1 subject's left, -1 right, 0 none
  bool upper = false;  // eyes, lids, brows
  bool lower = false;  // mouth, jaw, visemes
};
CueKind kind_of(const std::string& name) {
  const std::string key = canonical_name(name);
  CueKind k;
  if (key.ends_with("|l")) k.side = 1;
  if (key.ends_with("|r")) k.side = -1;
  const auto has = [&](const char* w) { return key.find(w) != std::string::npos; };
  k.upper = has("eye") || has("blink") || has("brow");
  k.lower = !k.upper && (has("mouth") || has("jaw") || has("viseme") || has("lip"));
  return k;
}

// The face's frame on one mesh, from its cue points (in the target's frame).
struct FaceFrame {
  Eigen::Vector3d x, up, forward;  // subject's left, up, facing direction
  Eigen::Vector3d eyes, mouth;     // mid-eye and mouth points
  double eye_distance = 0;
  bool valid = false;
};

FaceFrame face_frame(const std::vector<Eigen::Vector3d>& points, const std::vector<CueKind>& kinds) {
  Eigen::Vector3d left = Eigen::Vector3d::Zero(), right = left, upper = left, lower = left;
  int nl = 0, nr = 0, nu = 0, nd = 0;
  for (size_t k = 0; k < points.size(); ++k) {
    if (kinds[k].upper && kinds[k].side > 0) left += points[k], ++nl;
    if (kinds[k].upper && kinds[k].side < 0) right += points[k], ++nr;
    if (kinds[k].upper) upper += points[k], ++nu;
    if (kinds[k].lower) lower += points[k], ++nd;
  }
  FaceFrame f;
  if (!nl || !nr || !nd) return f;
  left /= nl, right /= nr, upper /= nu, lower /= nd;
  f.eye_distance = (left - right).norm();
  if (!(f.eye_distance > 0)) return f;
  f.x = (left - right) / f.eye_distance;
  f.up = (upper - lower) - (upper - lower).dot(f.x) * f.x;
  if (!(f.up.norm() > 0.1 * f.eye_distance)) return f;
  f.up.normalize();
  // Subject's left x up = forward for a right-handed frame (left +X, up +Y,
  // facing +Z; Godette's left -X gives -Z).
  f.forward = f.x.cross(f.up);
  f.eyes = 0.5 * (left + right);
  f.mouth = lower;
  f.valid = true;
  return f;
}

// Geometric extremes of one mesh (positions P in the target's frame): the
// nose tip and the chin, near the midline; -1 where no vertex qualifies.
std::pair<int, int> extremes(const Eigen::MatrixXd& P, const Eigen::MatrixXi& F, const FaceFrame& f) {
  const std::vector<uint8_t> rim = boundary_vertices(F, static_cast<int>(P.rows()));
  const double h = (f.eyes - f.mouth).dot(f.up);  // eye-to-mouth height
  int nose = -1, chin = -1;
  double nose_score = 0, chin_score = 0;
  for (Eigen::Index v = 0; v < P.rows(); ++v) {
    if (rim[static_cast<size_t>(v)]) continue;
    const Eigen::Vector3d p = P.row(v).transpose();
    if (std::abs((p - f.eyes).dot(f.x)) > 0.2 * f.eye_distance) continue;
    const double up = (p - f.mouth).dot(f.up), fwd = (p - f.eyes).dot(f.forward);
    if (up > 0.15 * h && up < 0.85 * h && (nose < 0 || fwd > nose_score)) nose = static_cast<int>(v), nose_score = fwd;
    if (up < -0.3 * h && up > -1.2 * h && (chin < 0 || fwd - up > chin_score))
      chin = static_cast<int>(v), chin_score = fwd - up;
  }
  return {nose, chin};
}

// Inner and outer extremes along the face's left-right axis of the region an
// eye's blink moves (moving_region at `share`): the eye corners. `side` +1
// for the subject's left eye (outer = most to the left).
std::pair<int, int> eye_corners(const Eigen::MatrixXd& P, const Eigen::MatrixXi& F, const Eigen::MatrixXd& D,
                                const FaceFrame& f, int side, double share) {
  int inner = -1, outer = -1;
  double lo = 0, hi = 0;
  for (int v : moving_region(F, D, share, 0.0)) {
    const double x = side * (P.row(v).transpose() - f.eyes).dot(f.x);
    if (inner < 0 || x < lo) inner = v, lo = x;
    if (outer < 0 || x > hi) outer = v, hi = x;
  }
  return {inner, outer};
}

}  // namespace

ProposedMarkers propose_markers(const BlendshapeSet& source, const BlendshapeSet& target,
                                const std::vector<NamePair>& names, const std::vector<Marker>& seeds,
                                const std::string& target_path, const AutoMarkerOptions& o) {
  ProposedMarkers out;
  // 1. Expression cues.
  std::vector<Marker> cues;
  std::vector<CueKind> kinds;
  std::vector<const NamePair*> cue_pair;
  const double source_motion = o.min_motion * principal_diagonal(source.neutral.V);
  const double target_motion = o.min_motion * principal_diagonal(target.neutral.V);
  for (const NamePair& p : names) {
    const int k = source.find(p.source);
    if (k < 0 || !p.in_target) continue;  // the target has no such shape to take a cue from
    const int s =
        expression_peak(source.neutral.V, source.neutral.F, source.shapes[static_cast<size_t>(k)] - source.neutral.V,
                        o.peak_share, source_motion);
    const int t = expression_peak(target.neutral.V, target.neutral.F, displacement(target, p.target), o.peak_share,
                                  target_motion);
    if (s < 0 || t < 0) {
      out.dropped.push_back(p.source + " -> " + p.target_label() + ": does not move on the " +
                            (s < 0 ? "source" : "target"));
      continue;
    }
    cues.push_back({s, t, p.source + "_peak", 0});
    kinds.push_back(kind_of(p.source));
    cue_pair.push_back(&p);
  }

  // 2. Rough alignment, dropping inconsistent cues.
  const auto fit_all = [&](const std::vector<Marker>& kept) {
    std::vector<Marker> all = seeds;
    all.insert(all.end(), kept.begin(), kept.end());
    return fit_marker_similarity(source.neutral.V, target.neutral.V, all, target_path + " (proposed markers)");
  };
  const auto spread = [&](const std::vector<Marker>& kept) {
    Eigen::MatrixXd T(static_cast<Eigen::Index>(seeds.size() + kept.size()), 3);
    Eigen::Index r = 0;
    for (const Marker& m : seeds) T.row(r++) = target.neutral.V.row(m.target_vertex);
    for (const Marker& m : kept) T.row(r++) = target.neutral.V.row(m.target_vertex);
    return std::sqrt((T.rowwise() - T.colwise().mean()).rowwise().squaredNorm().mean());
  };
  if (seeds.size() + cues.size() < 3)
    throw InputError(target_path + ": only " + std::to_string(seeds.size() + cues.size()) +
                     " marker cues (same-named expressions that move on both characters, plus seed markers); "
                     "at least 3 are needed: pair more expressions with --pairs or give seed markers");
  out.similarity = fit_all(cues);
  while (seeds.size() + cues.size() > 3) {
    const Eigen::VectorXd& r = out.similarity.residual;
    Eigen::Index worst = 0;
    r.tail(static_cast<Eigen::Index>(cues.size())).maxCoeff(&worst);
    const double limit = o.outlier * spread(cues);
    const double worst_r = r(static_cast<Eigen::Index>(seeds.size()) + worst);
    if (worst_r <= limit) break;
    out.dropped.push_back(cues[static_cast<size_t>(worst)].label + ": " + short_number(worst_r) +
                          " from its partner after the alignment (limit " + short_number(limit) + ")");
    cues.erase(cues.begin() + worst);
    kinds.erase(kinds.begin() + worst);
    cue_pair.erase(cue_pair.begin() + worst);
    out.similarity = fit_all(cues);
  }

  // 3. Extremes in each mesh's face frame.
  const Eigen::MatrixXd PS = out.similarity.transform.apply(source.neutral.V);  // aligned source
  std::vector<Marker> extreme;
  {
    std::vector<Eigen::Vector3d> ps, pt;
    for (const Marker& m : cues) {
      ps.push_back(PS.row(m.source_vertex).transpose());
      pt.push_back(target.neutral.V.row(m.target_vertex).transpose());
    }
    const FaceFrame fs = face_frame(ps, kinds), ft = face_frame(pt, kinds);
    if (fs.valid && ft.valid) {
      const auto [sn, sc] = extremes(PS, source.neutral.F, fs);
      const auto [tn, tc] = extremes(target.neutral.V, target.neutral.F, ft);
      if (sn >= 0 && tn >= 0) extreme.push_back({sn, tn, "nose_tip", 0});
      if (sc >= 0 && tc >= 0) extreme.push_back({sc, tc, "chin", 0});
      for (size_t k = 0; k < cues.size(); ++k) {
        const NamePair& p = *cue_pair[k];
        if (kinds[k].side == 0 || canonical_name(p.source).find("blink") == std::string::npos) continue;
        const int side = kinds[k].side;
        const auto [si, so] = eye_corners(PS, source.neutral.F,
                                          source.shapes[static_cast<size_t>(source.find(p.source))] - source.neutral.V,
                                          fs, side, o.corner_share);
        const auto [ti, to] =
            eye_corners(target.neutral.V, target.neutral.F, displacement(target, p.target), ft, side, o.corner_share);
        const std::string suffix = side > 0 ? "_L" : "_R";
        extreme.push_back({si, ti, "eye_inner_corner" + suffix, 0});
        extreme.push_back({so, to, "eye_outer_corner" + suffix, 0});
      }
    } else {
      out.dropped.push_back(
          "nose_tip, chin, eye corners: no face frame (needs left and right eye cues and a mouth cue)");
    }
  }

  // 4. Merge pairs that are too close on either mesh.
  const double spacing = o.min_spacing * spread(cues);
  const auto add = [&](const Marker& m) {
    for (const Marker& kept : out.markers) {
      const double ds = (PS.row(m.source_vertex) - PS.row(kept.source_vertex)).norm();
      const double dt = (target.neutral.V.row(m.target_vertex) - target.neutral.V.row(kept.target_vertex)).norm();
      if (ds < spacing || dt < spacing) {
        out.dropped.push_back(m.label + ": within " + short_number(spacing) + " of " + kept.label);
        return;
      }
    }
    out.markers.push_back(m);
  };
  for (const Marker& m : seeds) out.markers.push_back(m);
  for (const Marker& m : cues) add(m);
  for (const Marker& m : extreme) add(m);
  for (Marker& m : out.markers) m.line = 0;
  return out;
}

}  // namespace keysmith
