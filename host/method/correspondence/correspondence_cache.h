// The correspondence saved to a file and reused when the same pair comes back
// (`--correspondence FILE`): users transfer many sets between the same two
// characters, and the file also records the quality report.
//
// File format (text, one record per line, numbers as printed by %.17g so that
// doubles round-trip exactly):
//   keysmith-correspondence 1
//   key <source vertices> <source triangles> <target vertices> <target triangles> <hash, 16 hex digits>
//   kind <text>
//   similarity <scale> <rotation, 9 numbers row by row> <translation, 3 numbers>
//   quality <markers> <scale> <rotation_degrees> <marker_mean> <marker_max> <source_vertices> <fitted_vertices>
//           <residual_mean> <residual_p95> <residual_max> <target_triangles> <corresponded_triangles>
//           <matched_triangles> <target_pieces> <corresponded_pieces> <rows> <seconds>      (one line)
//   warnings <count>, then one warning per line
//   rows <count>, then `<source triangle> <target triangle>` per line
//   vertices <count>, then `<s0> <s1> <s2> <w0> <w1> <w2>` per target file vertex
// The hash (FNV-1a, 64 bits) covers both neutrals' positions and triangles,
// the marker pairs and every CorrespondenceOptions field, so a file made for
// another pair, other markers or other settings is recomputed, never reused.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "host/method/correspondence/correspondence_solve.h"

namespace keysmith {

struct CorrespondenceKey {
  int source_vertices = 0, source_triangles = 0, target_vertices = 0, target_triangles = 0;
  uint64_t hash = 0;
  bool operator==(const CorrespondenceKey&) const = default;
};

CorrespondenceKey correspondence_key(const Mesh& source, const Mesh& target, const std::vector<Marker>& markers,
                                     const CorrespondenceOptions& options);

struct CachedCorrespondence {
  Correspondence correspondence;
  CorrespondenceQuality quality;
};

// The file's correspondence when it exists and was made for `key`; nullopt
// when it does not exist or was made for another pair (`why` then says which).
// Throws InputError "<path>: line N: ..." when a file for this key is malformed.
std::optional<CachedCorrespondence> load_correspondence(const std::string& path, const CorrespondenceKey& key,
                                                        std::string* why = nullptr);

// Writes the file atomically (host/core/atomic_file.h).
void save_correspondence(const std::string& path, const CorrespondenceKey& key, const Correspondence& c,
                         const CorrespondenceQuality& q);

// What a job needs: the file's correspondence when it matches, else a fresh
// solve, saved to `path` (when not empty). `note` says which happened.
struct ResolvedCorrespondence {
  Correspondence correspondence;
  CorrespondenceQuality quality;
  bool loaded = false;
  std::string note;
};
ResolvedCorrespondence load_or_solve_correspondence(const std::string& path, const Mesh& source, const Mesh& target,
                                                    const std::vector<Marker>& markers, const std::string& markers_path,
                                                    const CorrespondenceOptions& options = {});

}  // namespace keysmith
