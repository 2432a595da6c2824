// Marker-driven correspondence between characters of different topology
// (docs/method.md §1, Sumner & Popović 2004 §5).
//
// 1. Align: the similarity fitted to the markers (similarity.h) brings the
//    source neutral into the target's frame.
// 2. Deform the aligned source onto the target: minimise
//        wS E_smooth + wI E_identity + (wC / e^2) E_closest
//    over the source vertices and one free fourth vertex per triangle
//    (Sumner's v4), with every marker's source vertex held at its target
//    vertex (hard constraints). E_smooth ties adjacent triangles' gradients,
//    E_identity keeps each gradient near I, E_closest pulls every vertex to
//    the closest compatible target point (normals within 90 degrees, closer
//    than a cap, not on the target's open boundary), found with Embree. e is
//    the aligned source's mean edge length, so one set of weights serves a
//    head in centimetres and one in metres. First wC = 0, then wC rising over
//    the steps; each step factors the system once (SimplicialLDLT, pattern
//    analysed once) and back-substitutes x, y, z together.
// 3. Triangle rows in both directions: every target triangle of a
//    corresponded piece takes the source triangle under its centroid's closest
//    compatible point on the deformed source (so every such target triangle
//    has one); every source triangle whose centroid lies within the cap of a
//    compatible target point (off the boundary) adds the target triangle
//    under that point. Sumner compares centroids; the closest point on the
//    surface is used instead because the two meshes' triangles differ in size
//    (MakeHuman's whole head has 8524 triangles, ICT's face alone 13120): the
//    nearest centroid can belong to a neighbour of the large triangle that
//    actually lies under the point.
// 4. Each target vertex of a corresponded piece gets its closest compatible
//    point on the deformed source, as barycentric weights of a source triangle.
//
// Parts (docs/method.md, "Separate parts"): the target is cut
// into connected pieces (after welding coincident vertices). A piece is
// corresponded only when a marker's target vertex lies on it (or, as an
// option, when the fitted source covers most of it). Only
// corresponded pieces are closest-point candidates, get energy rows and
// source points; every other piece (ICT's eyeballs, teeth, gums and tongue;
// Godette's pieces without a marker) gets none, which the pipeline turns into
// "held at rest": a target triangle in no row takes no gradient, a vertex in no
// row is held at its rest position, and a zero-weight source point anchors to
// rest. So an eyeball can never match a lip. To carry a part along, put a
// marker on it.
#pragma once

#include "keysmith/options.h"

#include <Eigen/Core>
#include <string>
#include <vector>

#include "host/core/mesh.h"
#include "host/io/markers.h"
#include "host/method/correspondence/correspondence.h"

namespace keysmith {

// solve_correspondence refuses markers (InputError, exit 2) whose median
// misfit after the similarity exceeds this share of the target's diagonal, in
// %, even for the similarity fitted to the best three of them: the shared
// pairs' markers misfit by 1.0% on average, 3.0% at most (MakeHuman -> ICT
// face) and 2.7%, 5.3% (-> the cartoon Godette), so a median beyond every one
// of those is no face's proportions; markers on renumbered vertices (the ICT
// face exported again split at every corner: 12.5%) scatter over the head.
inline constexpr double kRenumberedMarkerMedian = 6.0;

// CorrespondenceOptions::keep_rest_distance by default (`--keep-rest`),
// chosen on the validation half of MakeHuman -> ICT face
// (scripts/choose_defaults.sh, EVALUATION.md).
inline constexpr double kKeepRestDistance = defaults::keep_rest;  // include/keysmith/options.h

struct CorrespondenceOptions {
  // Sumner's weights (docs/method.md §1): smoothness, identity, and the
  // closest-point weight per step after the first (wC = 0) solve, rising
  // geometrically from 1 to 5000 in four steps.
  double smoothness_weight = 1.0;
  double identity_weight = 0.001;
  std::vector<double> closest_weights = {1.0, 17.1, 292.4, 5000.0};
  // Closest-point searches and solves per wC step; the factorisation is
  // redone for each (the set of matched vertices changes).
  int iterations_per_step = 1;
  // Compatible normals: within this angle (degrees).
  double max_normal_angle = 90.0;
  // A closest point farther than this (fraction of the target's
  // principal_diagonal, host/core/mesh_ops.h: the same for the target turned
  // or moved) is no match. 2% (5 mm on ICT's face, diagonal 27 cm): wide
  // enough to catch the surface between the markers after the wC = 0 solve,
  // narrow enough to leave most of MakeHuman's mouth bag and eye pits, which
  // lie deeper behind ICT's open mouth and eyes.
  double max_distance = 0.02;
  // A closest point on the target's open boundary (rim, eye and mouth holes)
  // is no match: the source vertex lies beyond the target's surface there, and
  // pulling it onto the rim would crush its triangles into a seam.
  bool reject_boundary = true;
  // Also correspond a target piece without a marker when the part of the
  // source that landed on the target covers at least `piece_coverage` of its
  // area (within max_distance, compatible normals). Off by default: proximity
  // cannot tell a part that rides on the skin (Godette's lash arcs and blush
  // discs) from one that merely lies behind it (ICT's irises sit within a
  // source edge length of MakeHuman's closed lids, its front teeth of the
  // mouth bag, and half of each is covered), so parts follow markers only.
  bool correspond_covered_pieces = false;
  double piece_coverage = 0.5;
  // A target triangle of a corresponded piece whose centroid lies farther
  // than this (fraction of the target's diagonal) from every compatible point
  // of the fitted source keeps its rest shape (Correspondence::kKeepRest)
  // instead of copying the nearest source triangle, however unlike: where the
  // source has no surface (the neck and scalp beyond a face-only source, a
  // mouth socket behind its lips) the target bends smoothly with its
  // neighbours. 0: every triangle copies its nearest source triangle.
  double keep_rest_distance = kKeepRestDistance;
};

struct CorrespondenceQuality {
  int markers = 0;
  double scale = 1.0, rotation_degrees = 0;  // of the similarity
  double marker_mean = 0, marker_max = 0;    // marker misfit after the similarity, % of the diagonal
  int source_vertices = 0;
  // Source vertices matched in the last step (a compatible target point
  // within max_distance, off the boundary), and the fit residual: their
  // distance after the fit to the closest compatible target point, in % of
  // the target's principal_diagonal (the lengths of this file all are).
  int fitted_vertices = 0;
  double residual_mean = 0, residual_p95 = 0, residual_max = 0;
  int target_triangles = 0;
  int corresponded_triangles = 0;  // triangles of corresponded pieces
  int matched_triangles = 0;       // of those, with at least one energy row
  int kept_rest_triangles = 0;     // of those, kept at rest: no source surface within keep_rest_distance
  int target_pieces = 0, corresponded_pieces = 0;
  int rows = 0;
  double seconds = 0;
  std::vector<std::string> warnings;  // where the fit is poor, one line each
  // Matched share of the corresponded pieces' triangles.
  double matched_share() const {
    return corresponded_triangles > 0 ? static_cast<double>(matched_triangles) / corresponded_triangles : 0.0;
  }
};

struct CorrespondenceSolve {
  Correspondence correspondence;
  CorrespondenceQuality quality;
  Eigen::MatrixXd deformed_source;  // #V(source file) x 3: the fitted source, in the target's frame
};

// The whole correspondence of `source` onto `target` (neutrals) under
// `markers` (already checked, e.g. by read_markers). `markers_path` names them
// in errors. Throws InputError for markers that cannot fix the alignment,
// NumericalError when a solve fails.
CorrespondenceSolve solve_correspondence(const Mesh& source, const Mesh& target, const std::vector<Marker>& markers,
                                         const std::string& markers_path, const CorrespondenceOptions& options = {});

// The quality report as lines for a job's notes (JobResult::notes): residual,
// matched share, pieces left at rest, then each warning.
std::vector<std::string> quality_notes(const CorrespondenceQuality& quality);

}  // namespace keysmith
