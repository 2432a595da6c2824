// Which expressions an artist should sculpt first (the paper is silent): a
// greedy ranking of the source's expressions by how much of the whole set
// they would explain as training examples.
//
// Retarget blends each region of an expression from the examples' motion in
// that region (docs/method.md §3), so a set of examples serves an expression well
// where its displacement lies close to the examples' (bounded) blend, region
// by region. The ranking adds, one at a time, the expression that leaves the
// smallest share of each expression's displacement unexplained, averaged over
// the expressions (each counts alike, a blink as much as jawOpen); with
// mirrored examples, choosing a one-sided expression also brings its
// opposite side (as retarget would mirror it). Given the examples an artist
// has already sculpted, the ranking goes on from them: which to sculpt next.
#pragma once

#include <string>
#include <vector>

#include "host/core/mesh.h"
#include "host/io/regions.h"

namespace keysmith {

struct SuggestOptions {
  int count = 5;
  bool mirror = true;  // a one-sided pick also covers its opposite-side expression
  // Expressions that may be picked (those the target will have a shape for);
  // empty: any. Coverage is still measured over every source expression.
  std::vector<std::string> candidates;
  // Expressions already sculpted (source names): the ranking starts from
  // them (and from their opposite sides, with `mirror`) and picks `count` more.
  std::vector<std::string> have;
};

struct Suggestion {
  std::string name;      // source expression
  std::string mirrored;  // its opposite side brought in by mirroring, or empty
  // Mean over the source's moving expressions of the share of each one's
  // displacement energy that the picks so far leave unexplained (0: all).
  double unexplained = 1.0;
};

struct SuggestionRanking {
  // SuggestOptions::have, then the opposite sides they bring by mirroring.
  std::vector<std::string> have;
  // The share they leave unexplained on their own (1 with none).
  double unexplained_by_have = 1.0;
  std::vector<Suggestion> picks;  // best first
};

// `regions` label the source's triangles. Throws InputError (naming
// `source_path`) when the source has no expression that moves, or a candidate
// or an expression it already has is not one of its expressions.
SuggestionRanking suggest_examples(const BlendshapeSet& source, const std::string& source_path, const Regions& regions,
                                   const SuggestOptions& options);

}  // namespace keysmith
