// Marker pairs proposed from what two characters already share, for
// `keysmith markers`. A user edits the file and reruns.
//
// 1. Expression cues: every source expression paired by name with a target
//    shape (host/io/pairs.h) moves the same feature on both characters. Its peak
//    is the displacement-weighted centroid of the vertices that move at least
//    `peak_share` of the expression's largest displacement, snapped to the
//    nearest of those vertices (the centroid of a ring-shaped region such as
//    a pucker's lies in the mouth slit; the snap keeps it on the lips). A
//    centroid rather than the single largest displacement: one stray vertex
//    (MakeHuman's noseSneerLeft peaks above the brow) moves it little.
// 2. Rough alignment: a similarity fitted to the cues (and seed markers)
//    with the worst cues dropped one by one while any lies farther than
//    `outlier` of the cues' spread from its partner.
// 3. Geometric extremes in the face's own frame (left-right from the sided
//    cues, up from the mouth cues to the eye cues, forward from the face's
//    normals): the nose tip (most forward point between the eyes and the
//    mouth, near the midline), the chin (most forward-and-down point below
//    the mouth, near the midline), and each eye's inner and outer corner (the
//    left-right extremes of the region its blink moves), found on each mesh
//    after the alignment.
// 4. Pairs closer than `min_spacing` of the cues' spread on either mesh are
//    merged (the first kept: seeds, then cues in source order, then extremes).
#pragma once

#include <string>
#include <vector>

#include "host/core/mesh.h"
#include "host/io/markers.h"
#include "host/io/pairs.h"
#include "host/method/correspondence/similarity.h"

namespace keysmith {

struct AutoMarkerOptions {
  double peak_share = 0.6;
  // Expressions whose largest displacement is below this fraction of the
  // mesh's bounding-box diagonal are ignored on either side (empty or
  // visibility-toggle shapes).
  double min_motion = 1e-3;
  // A cue farther than this fraction of the cues' RMS spread from its partner
  // after the similarity is dropped as inconsistent.
  double outlier = 0.25;
  double min_spacing = 0.08;
  // The eye corners are the left-right extremes of the region a blink moves
  // by at least this share of its peak.
  double corner_share = 0.2;
};

struct ProposedMarkers {
  std::vector<Marker> markers;       // labels name the rule, e.g. "eyeBlinkLeft_peak", "nose_tip"
  std::vector<std::string> dropped;  // cues left out and why, one line each
  SimilarityFit similarity;          // the rough alignment, fitted to the kept cues and seeds
};

// Proposes markers between `source` and `target` from the expression pairs
// `names` (match_names) and optional `seeds` (kept as given). Throws
// InputError naming `target_path` when fewer than 3 usable pairs span a plane.
ProposedMarkers propose_markers(const BlendshapeSet& source, const BlendshapeSet& target,
                                const std::vector<NamePair>& names, const std::vector<Marker>& seeds,
                                const std::string& target_path, const AutoMarkerOptions& options = {});

}  // namespace keysmith
