// keysmith markers: proposes marker pairs between two characters of different
// topology from what they share (same-named expressions, geometric extremes),
// writes them for the user to edit, and reports the correspondence they give.
#include <cstdio>
#include <optional>

#include "host/io/blendshape_io.h"
#include "host/io/markers.h"
#include "host/io/pairs.h"
#include "host/method/correspondence/auto_markers.h"
#include "host/method/correspondence/correspondence_solve.h"
#include "tools/cli.h"

namespace keysmith::cli {

namespace ks = keysmith;

int cmd_markers(int argc, char** argv) {
  const Options o = parse(argc, argv, 2, command_spec("markers"));
  if (!o.positional.empty()) throw UsageError("markers takes no positional argument '" + o.positional[0] + "'");
  const std::string out_path = o.require("out");
  const CharacterPair pair = read_character_pair(o);
  const std::string &source_path = pair.source_path, &target_path = pair.target_path;
  const ks::BlendshapeSet &source = pair.source, &target = pair.target;
  const auto& names = pair.names;
  std::vector<ks::Marker> seeds;
  if (auto seed_path = o.get("markers"))
    seeds = ks::read_markers(*seed_path, source.vertex_count(), target.vertex_count());

  const ks::ProposedMarkers proposed = ks::propose_markers(source, target, names, seeds, target_path);
  std::vector<std::string> header = {
      "Proposed by `keysmith markers` from " + source_path + " (source) to " + target_path + " (target).",
      "Columns: source_vertex target_vertex label; 0-based vertex indices in the files' vertex order.",
      "Labels name the rule: <expression>_peak = where that expression moves most on both characters;",
      "nose_tip, chin, eye_*_corner = geometric extremes after the alignment. Edit freely and rerun.",
      std::to_string(seeds.size()) + " seed markers" + (seeds.empty() ? "" : " from " + *o.get("markers")) +
          " come first, unchanged."};
  for (const std::string& d : proposed.dropped) header.push_back("left out: " + d);
  ks::write_markers(out_path, proposed.markers, header);

  const ks::CorrespondenceSolve solved =
      ks::solve_correspondence(source.neutral, target.neutral, proposed.markers, out_path);
  std::printf("markers: %zu pairs written to %s (%zu seeds, %zu cues left out); correspondence computed in %.2f s\n",
              proposed.markers.size(), out_path.c_str(), seeds.size(), proposed.dropped.size(), solved.quality.seconds);
  for (const std::string& line : ks::quality_notes(solved.quality)) std::fprintf(stderr, "note: %s\n", line.c_str());
  return 0;
}

}  // namespace keysmith::cli
