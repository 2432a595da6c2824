// Edit distance of two strings (insertions, deletions, substitutions and
// adjacent swaps, each 1: the optimal string alignment distance), for "did
// you mean" suggestions of misspelt options and shape names.
#pragma once

#include <algorithm>
#include <string>
#include <vector>

namespace keysmith {

inline size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::vector<size_t>> d(a.size() + 1, std::vector<size_t>(b.size() + 1));
  for (size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (size_t i = 1; i <= a.size(); ++i)
    for (size_t j = 1; j <= b.size(); ++j) {
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1])
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  return d[a.size()][b.size()];
}

// How far a name may be from a candidate to be suggested: one edit for a
// short name, two from nine characters on.
inline size_t suggestion_distance(const std::string& name) {
  return std::max<size_t>(1, std::min<size_t>(2, name.size() / 3));
}

}  // namespace keysmith
