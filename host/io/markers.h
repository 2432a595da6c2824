// Marker pairs for characters of different topology (docs/method.md §1, Sumner §5):
// a source vertex and the target vertex at the same facial feature.
//
// File format (the one of data/markers_*.txt): `#` comment lines and
// blank lines, then one pair per line,
//     source_vertex target_vertex label
// with 0-based vertex indices in the files' own vertex order and an optional
// label (the rest of the line, e.g. `nose_tip`).
#pragma once

#include <string>
#include <vector>

namespace keysmith {

struct Marker {
  int source_vertex = 0;
  int target_vertex = 0;
  std::string label;  // may be empty
  int line = 0;       // line in the markers file; 0 when not read from one
};

// Reads a markers file and checks it against the two meshes' vertex counts.
// Throws InputError "<path>: line N: <cause>" on a malformed line, a vertex
// index out of range, or a source or target vertex used by two markers; and
// "<path>: no marker pairs" for a file without any.
std::vector<Marker> read_markers(const std::string& path, int source_vertex_count, int target_vertex_count);

// The same checks on markers made in code (line numbers as given, 0 if none).
// `path` names where they came from in the messages.
void check_markers(const std::vector<Marker>& markers, const std::string& path, int source_vertex_count,
                   int target_vertex_count);

// Writes `markers` in the format above, `header` lines first as `# ` comments.
// Atomic (host/core/atomic_file.h); throws InputError when the file cannot be written.
void write_markers(const std::string& path, const std::vector<Marker>& markers, const std::vector<std::string>& header);

}  // namespace keysmith
