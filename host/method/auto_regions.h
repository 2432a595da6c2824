// Automatic regions (the paper paints 18 by hand and names automatic
// segmentation as future work): triangles that move together belong together.
// Each triangle is described by where it is and how it moves in the given
// displacement fields (the artist's examples, and optionally transferred
// expressions); k-means groups them, and mesh adjacency keeps every region one
// connected patch.
#pragma once

#include "keysmith/options.h"

#include <Eigen/Core>
#include <vector>

#include "host/core/mesh.h"
#include "host/io/regions.h"

namespace keysmith {

// The automatic-region policy, one for every command: the defaults below are
// what `retarget` uses when no regions are given and what `keysmith regions`
// writes, and `suggest` segments the source with them at its own count.
//
// 18 regions: chosen, with soft borders 0.3 and the ridge of
// region_weights.h, on the validation half of MakeHuman -> ICT face
// (scripts/choose_defaults.sh, EVALUATION.md): the fewest regions within 1%
// of the grid's best (0.4912% against 0.4870% at 36); the count matters
// little once borders are soft, and fewer regions set up faster.
inline constexpr int kRetargetRegionCount = defaults::region_count;  // include/keysmith/options.h
// Position 100 times the examples' motion makes regions compact patches; on
// MakeHuman -> ICT face with 36 regions, held-out error 0.534% against 0.560%
// at weight 1 (EVALUATION.md).
inline constexpr double kCompactRegionPositionWeight = 100.0;
// `suggest` asks which expressions span the set, not how finely to blend: the
// paper's 18 regions.
inline constexpr int kSuggestRegionCount = 18;

struct AutoRegionOptions {
  int count = kRetargetRegionCount;
  // Relative weight of position against motion in the triangle features. With
  // 1, a region spans about as far as it moves coherently; 0 clusters by motion
  // alone (patches may then be far apart and get split by the connectivity step).
  double position_weight = kCompactRegionPositionWeight;
  // Components smaller than this share of the mean region size are merged into
  // the neighbour they share most edges with.
  double min_component_share = 0.2;
  unsigned seed = 1;
  int restarts = 8;  // k-means runs from different seeds; the tightest is kept
  // Threads for the restarts and the final assignment; 0: one per hardware
  // thread. The labels do not depend on it.
  int threads = 0;
};

// `V`, `F` the target neutral; `displacements` fields #V x 3 (e.g. t_M - T0).
// Deterministic for a given seed, whatever the thread count.
Regions automatic_regions(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F,
                          const std::vector<Eigen::MatrixXd>& displacements, const AutoRegionOptions& options);

// The fields that drive automatic regions: displacement from the neutral of
// the target's shapes named in `examples`, or of all of them.
std::vector<Eigen::MatrixXd> example_displacements(const BlendshapeSet& target,
                                                   const std::vector<std::string>& examples);

// Writes one label per triangle, one per line (the format read_regions reads).
void write_regions(const Regions& regions, const std::string& path);

}  // namespace keysmith
