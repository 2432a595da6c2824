// Pairing source expressions with target shapes: pairs files and name matching.
#include "host/io/pairs.h"

#include <algorithm>
#include <cctype>
#include <map>
#include <string_view>
#include <unordered_map>
#include <unordered_set>

#include "host/core/edit_distance.h"
#include "host/core/errors.h"
#include "host/core/text_lines.h"

namespace keysmith {

namespace {

std::string lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return std::tolower(c); });
  return out;
}

// Non-empty pieces of `s` between runs of characters in `separators`.
std::vector<std::string_view> split(std::string_view s, std::string_view separators) {
  std::vector<std::string_view> parts;
  size_t i = 0;
  while (i < s.size()) {
    const size_t start = s.find_first_not_of(separators, i);
    if (start == std::string_view::npos) break;
    size_t end = s.find_first_of(separators, start);
    if (end == std::string_view::npos) end = s.size();
    parts.push_back(s.substr(start, end - start));
    i = end;
  }
  return parts;
}

bool is_separator(char c) { return c == '_' || c == '-' || c == '.' || c == ' '; }

struct SideSplit {
  std::string_view stem;
  char side = 0;  // 'l', 'r', or 0 for none
};

// Splits off a trailing side marker: camel-case `Left`/`Right`, or a separator
// (`_`, `.`, `-`, space) followed by `L`/`R` or `left`/`right` in any case.
SideSplit split_side(std::string_view name) {
  for (const auto& [word, side] :
       {std::pair{std::string_view("Left"), 'l'}, std::pair{std::string_view("Right"), 'r'}}) {
    // Camel case needs something before it, so a bare "Left" stays a name.
    if (name.size() > word.size() && name.ends_with(word) && !is_separator(name[name.size() - word.size() - 1]))
      return {name.substr(0, name.size() - word.size()), side};
  }
  const size_t sep = name.find_last_of("_.- ");
  if (sep == std::string_view::npos || sep == 0) return {name, 0};
  const std::string suffix = lower(name.substr(sep + 1));
  if (suffix == "l" || suffix == "left") return {name.substr(0, sep), 'l'};
  if (suffix == "r" || suffix == "right") return {name.substr(0, sep), 'r'};
  return {name, 0};
}

std::string join(const std::vector<std::string>& parts, const std::string& separator) {
  std::string out;
  for (size_t k = 0; k < parts.size(); ++k) out += (k ? separator : "") + parts[k];
  return out;
}

// Prefix for errors: the pairs file when there is one. Automatic matching has
// no file of its own to name.
std::string context(const std::string& pairs_path) { return pairs_path.empty() ? "" : pairs_path + ": "; }

}  // namespace

std::string NamePair::target_label() const { return join(target, "+"); }

std::string canonical_name(const std::string& name) {
  const SideSplit split = split_side(name);
  std::string key;
  for (const char c : split.stem)
    if (!is_separator(c)) key += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (split.side) key += std::string("|") + split.side;
  return key;
}

std::optional<std::string> opposite_side_name(const std::string& name) {
  const SideSplit split = split_side(name);
  if (!split.side) return std::nullopt;
  const std::string_view marker = std::string_view(name).substr(split.stem.size());
  // The marker as written, swapped letter for letter in its own case:
  // "Left" -> "Right", "_L" -> "_R", "_left" -> "_right", ".l" -> ".r".
  std::string swapped;
  for (const std::string_view word :
       {std::string_view("left"), std::string_view("right"), std::string_view("l"), std::string_view("r")}) {
    const std::string tail = lower(marker.substr(marker.size() >= word.size() ? marker.size() - word.size() : 0));
    if (tail != word || marker.size() < word.size()) continue;
    const std::string_view written = marker.substr(marker.size() - word.size());
    const std::string_view other = word == "left" ? "right" : word == "right" ? "left" : word == "l" ? "r" : "l";
    const bool upper_first = std::isupper(static_cast<unsigned char>(written.front()));
    const bool all_upper =
        std::all_of(written.begin(), written.end(), [](char c) { return std::isupper(static_cast<unsigned char>(c)); });
    for (size_t k = 0; k < other.size(); ++k)
      swapped += (all_upper && written.size() > 1) || (k == 0 && upper_first)
                     ? static_cast<char>(std::toupper(static_cast<unsigned char>(other[k])))
                     : other[k];
    return std::string(split.stem) + std::string(marker.substr(0, marker.size() - word.size())) + swapped;
  }
  return std::nullopt;
}

std::string output_name(const std::string& source_name, const std::vector<NamePair>& names) {
  std::string out = source_name;
  for (const NamePair& p : names)
    if (p.source == source_name && p.target.size() == 1) out = p.target.front();
  return out;
}

std::vector<NamePair> read_pairs(const std::string& path) {
  std::vector<NamePair> pairs;
  std::unordered_map<std::string, int> first_line;
  // Names may hold a '#': only a line that starts with one is a comment.
  read_text_lines(path, Comments::whole_line, [&](int line_number, std::string_view line) {
    const auto at_line = [&](const std::string& cause) {
      throw InputError(path + ": line " + std::to_string(line_number) + ": " + cause);
    };
    // Names may contain spaces when the file uses tabs; otherwise any blanks separate.
    const bool tabbed = line.find('\t') != std::string_view::npos;
    const auto fields = split(line, tabbed ? "\t" : " \t\v\f\r");
    if (fields.size() != 2) at_line("expected 'source<TAB>target', got " + std::to_string(fields.size()) + " fields");

    NamePair pair;
    pair.source = std::string(trim_blanks(fields[0]));
    pair.line = line_number;
    const std::string_view target = trim_blanks(fields[1]);
    for (size_t start = 0;;) {
      const size_t plus = target.find('+', start);
      const std::string_view part =
          trim_blanks(target.substr(start, plus == std::string_view::npos ? plus : plus - start));
      if (part.empty()) at_line("empty part in target '" + std::string(target) + "'");
      pair.target.emplace_back(part);
      if (plus == std::string_view::npos) break;
      start = plus + 1;
    }
    if (const auto [it, inserted] = first_line.emplace(pair.source, line_number); !inserted)
      at_line("source name '" + pair.source + "' given twice (first on line " + std::to_string(it->second) + ")");
    pairs.push_back(std::move(pair));
  });
  return pairs;
}

std::string did_you_mean_shape(const std::string& name, const std::vector<std::string>& candidates) {
  const std::string key = canonical_name(name);
  for (const std::string& c : candidates)
    if (canonical_name(c) == key) return " (did you mean '" + c + "'?)";
  std::string best;
  size_t best_distance = suggestion_distance(name) + 1;
  for (const std::string& c : candidates)
    if (const size_t d = edit_distance(name, c); d < best_distance) best_distance = d, best = c;
  return best.empty() ? "" : " (did you mean '" + best + "'?)";
}

std::vector<NamePair> pairs_in_target(const std::vector<NamePair>& names) {
  std::vector<NamePair> out;
  for (const NamePair& p : names)
    if (p.in_target) out.push_back(p);
  return out;
}

std::vector<NamePair> match_names(const std::vector<std::string>& source_names,
                                  const std::vector<std::string>& target_names,
                                  const std::optional<std::vector<NamePair>>& explicit_pairs,
                                  const std::string& pairs_path, std::vector<std::string>* warnings) {
  const std::unordered_set<std::string> targets(target_names.begin(), target_names.end());
  std::vector<NamePair> matched;

  if (explicit_pairs) {
    const std::unordered_set<std::string> sources(source_names.begin(), source_names.end());
    std::unordered_map<std::string, NamePair> by_source;
    for (NamePair pair : *explicit_pairs) {
      const size_t present = static_cast<size_t>(std::count_if(
          pair.target.begin(), pair.target.end(), [&](const std::string& t) { return targets.count(t) > 0; }));
      pair.in_target = present == pair.target.size();
      const std::string where = context(pairs_path) + (pair.line > 0 ? "line " + std::to_string(pair.line) + ": " : "");
      if (warnings && !sources.count(pair.source) && present == 0)
        warnings->push_back(where + "'" + pair.source + "' -> '" + pair.target_label() +
                            "' names neither a source expression nor a target shape");
      else if (warnings && present > 0 && !pair.in_target)
        warnings->push_back(where + "only some parts of '" + pair.target_label() +
                            "' are target shapes: not a training example");
      by_source.emplace(pair.source, std::move(pair));
    }
    for (const std::string& s : source_names)
      if (const auto it = by_source.find(s); it != by_source.end()) matched.push_back(it->second);
    return matched;
  }

  std::map<std::string, std::vector<std::string>> by_key;
  for (const std::string& t : target_names) by_key[canonical_name(t)].push_back(t);
  // The one target with canonical key `key`, "" if none; two is ambiguous.
  const auto unique_target = [&](const std::string& key, const std::string& source) -> std::string {
    const auto it = by_key.find(key);
    if (it == by_key.end()) return "";
    if (it->second.size() > 1)
      throw InputError(context(pairs_path) + "source shape '" + source + "' matches several target shapes: '" +
                       join(it->second, "', '") + "'; give a pairs file");
    return it->second.front();
  };

  for (const std::string& s : source_names) {
    NamePair pair;
    pair.source = s;
    const std::string key = canonical_name(s);
    if (targets.count(s)) {
      pair.target = {s};
    } else if (const std::string t = unique_target(key, s); !t.empty()) {
      pair.target = {t};
    } else if (key.find('|') == std::string::npos) {
      // A whole-face source against a target that splits it into halves.
      const std::string left = unique_target(key + "|l", s);
      const std::string right = unique_target(key + "|r", s);
      if (!left.empty() && !right.empty()) pair.target = {left, right};
    }
    if (!pair.target.empty()) matched.push_back(std::move(pair));
  }
  return matched;
}

}  // namespace keysmith
