#include "host/io/markers.h"

#include <charconv>
#include <sstream>
#include <string_view>
#include <unordered_map>

#include "host/core/atomic_file.h"
#include "host/core/errors.h"
#include "host/core/text_lines.h"

namespace keysmith {
namespace {

bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

// Next blank-separated field of `s` from `pos` (advanced past it); empty at the end.
std::string_view next_field(std::string_view s, size_t& pos) {
  while (pos < s.size() && is_blank(s[pos])) ++pos;
  const size_t start = pos;
  while (pos < s.size() && !is_blank(s[pos])) ++pos;
  return s.substr(start, pos - start);
}

std::string where(const std::string& path, int line) {
  return line > 0 ? path + ": line " + std::to_string(line) + ": " : path + ": ";
}

}  // namespace

std::vector<Marker> read_markers(const std::string& path, int source_vertex_count, int target_vertex_count) {
  std::vector<Marker> markers;
  // A '#' after the first field belongs to the label.
  read_text_lines(path, Comments::whole_line, [&](int line_number, std::string_view line) {
    size_t pos = 0;
    const std::string_view first = next_field(line, pos);
    const std::string_view second = next_field(line, pos);
    Marker m;
    m.line = line_number;
    const auto parse_index = [&](std::string_view field, int& out, const char* what) {
      const auto [end, ec] = std::from_chars(field.data(), field.data() + field.size(), out);
      if (field.empty() || ec != std::errc() || end != field.data() + field.size())
        throw InputError(where(path, line_number) + "expected 'source_vertex target_vertex label', the " + what +
                         " vertex '" + std::string(field) + "' is not an integer");
    };
    parse_index(first, m.source_vertex, "source");
    parse_index(second, m.target_vertex, "target");
    m.label = std::string(trim_blanks(line.substr(pos)));
    markers.push_back(std::move(m));
  });
  if (markers.empty())
    throw InputError(path + ": no marker pairs (expected 'source_vertex target_vertex label' lines)");
  check_markers(markers, path, source_vertex_count, target_vertex_count);
  return markers;
}

void check_markers(const std::vector<Marker>& markers, const std::string& path, int source_vertex_count,
                   int target_vertex_count) {
  std::unordered_map<int, int> source_line, target_line;  // vertex -> 1-based marker row or file line
  for (size_t k = 0; k < markers.size(); ++k) {
    const Marker& m = markers[k];
    const std::string at = where(path, m.line);
    const std::string name = m.label.empty() ? "" : " '" + m.label + "'";
    if (m.source_vertex < 0 || m.source_vertex >= source_vertex_count)
      throw InputError(at + "marker" + name + ": source vertex " + std::to_string(m.source_vertex) +
                       " is out of range (the source has " + std::to_string(source_vertex_count) + " vertices)");
    if (m.target_vertex < 0 || m.target_vertex >= target_vertex_count)
      throw InputError(at + "marker" + name + ": target vertex " + std::to_string(m.target_vertex) +
                       " is out of range (the target has " + std::to_string(target_vertex_count) + " vertices)");
    const int here = m.line > 0 ? m.line : static_cast<int>(k) + 1;
    const char* unit = m.line > 0 ? "line" : "marker";
    if (auto [it, fresh] = source_line.emplace(m.source_vertex, here); !fresh)
      throw InputError(at + "marker" + name + ": source vertex " + std::to_string(m.source_vertex) +
                       " is already used by " + unit + " " + std::to_string(it->second));
    if (auto [it, fresh] = target_line.emplace(m.target_vertex, here); !fresh)
      throw InputError(at + "marker" + name + ": target vertex " + std::to_string(m.target_vertex) +
                       " is already used by " + unit + " " + std::to_string(it->second));
  }
}

void write_markers(const std::string& path, const std::vector<Marker>& markers,
                   const std::vector<std::string>& header) {
  std::ostringstream out;
  for (const std::string& h : header) out << "# " << h << "\n";
  for (const Marker& m : markers) {
    out << m.source_vertex << " " << m.target_vertex;
    if (!m.label.empty()) out << " " << m.label;
    out << "\n";
  }
  write_text_atomically(path, out.str());
}

}  // namespace keysmith
