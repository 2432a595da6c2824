// The shared data's MakeHuman head -> ICT face pair (data/), loaded
// as the real-data tests and studies use it: both sets, the 61 markers and
// the pairs file.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "host/io/blendshape_io.h"
#include "host/io/markers.h"
#include "host/io/pairs.h"
#include "host/method/correspondence/correspondence_solve.h"
#include "tests/support/test_data.h"

namespace keysmith::testing {

inline const std::string kSharedData = kDataDir;

inline bool has_shared_data() { return std::filesystem::exists(kSharedData + "/ict/ict_face.glb"); }

struct MakeHumanToIctFace {
  std::string source_path = kSharedData + "/makehuman/makehuman_head.glb";
  std::string target_path = kSharedData + "/ict/ict_face.glb";
  std::string pairs_path = kSharedData + "/pairs_makehuman_head_to_ict.tsv";
  BlendshapeSet source = read_gltf(source_path), target = read_gltf(target_path);
  std::vector<Marker> markers = read_markers(kSharedData + "/markers_makehuman_head_to_ict_face.txt",
                                             source.vertex_count(), target.vertex_count());
  std::vector<NamePair> pairs = read_pairs(pairs_path);

  // The source expressions the target names, through the pairs file.
  std::vector<NamePair> matched_names() const { return match_names(source.names, target.names, pairs, pairs_path); }
  // The correspondence of the markers with the default options.
  CorrespondenceSolve default_correspondence() const {
    return solve_correspondence(source.neutral, target.neutral, markers, "markers");
  }
};

}  // namespace keysmith::testing
