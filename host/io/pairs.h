// Which source expression becomes which target shape.
//
// A pairs file has one `source_name<TAB>target_name` per line (`#` comments and
// blank lines ignored). A target name `A+B` means the target splits that
// expression into halves (ICT-FaceKit's `browInnerUp_L+browInnerUp_R`): as a
// training example it is the sum of both deltas, and the output shape takes the
// source's name.
//
// Without a pairs file, names match exactly, else through the common ARKit
// spellings: `eyeBlinkLeft` = `eyeBlink_L` = `EyeBlink_Left` (case, separators
// and the side suffix are normalised). A source name with no match whose
// `_L`/`_R` halves both exist in the target pairs with `A_L+A_R`.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "host/core/mesh.h"

namespace keysmith {

struct NamePair {
  std::string source;               // source expression name
  std::vector<std::string> target;  // one target shape, or the parts of an `A+B` split
  int line = 0;                     // line in the pairs file; 0 when not read from one
  // Every target part is a shape of the target: the pair can be a training
  // example. false: a pairs file's entry that only names the output shape
  // (the target has no such shape yet).
  bool in_target = true;
  std::string target_label() const;  // "A" or "A+B"
};

// Reads a pairs file; throws InputError naming the file and line on a malformed
// line or a source name given twice.
std::vector<NamePair> read_pairs(const std::string& path);

// Canonical key of an expression name for spelling-insensitive matching:
// lower case, separators removed, side suffix as "|l" or "|r".
// canonical_name("eyeBlinkLeft") == canonical_name("eyeBlink_L").
std::string canonical_name(const std::string& name);

// The same expression on the subject's other side, spelled as `name` spells
// its side: "mouthSmileLeft" -> "mouthSmileRight", "eyeBlink_L" ->
// "eyeBlink_R", "blink_left" -> "blink_right"; nullopt for a name with no side
// ("jawOpen", "browInnerUp").
std::optional<std::string> opposite_side_name(const std::string& name);

// The name a result for source expression `source_name` is written under: the
// target's where `names` pairs it with one target shape, else the source's
// (a split `A+B` pair keeps the source's name).
std::string output_name(const std::string& source_name, const std::vector<NamePair>& names);

// Resolves, for every source name, the target shape(s) it pairs with among
// `target_names`: from `explicit_pairs` when given, else by name matching.
// Returns one entry per source name that found a partner, in source order.
//
// A pairs file is a naming table, kept per naming convention and used on any
// target: its entry for a source expression names the output shape whether or
// not the target has that shape yet (in_target false: not an example; the
// same file works on a target with only its five sculpted examples, and on
// keysmith's own output). An entry that names neither a source expression
// nor a target shape, or a split `A+B` with only some parts in the target,
// is a line of `warnings` ("<pairs>: line 7: 'browDownLeft' ... "), not an
// error.
std::vector<NamePair> match_names(const std::vector<std::string>& source_names,
                                  const std::vector<std::string>& target_names,
                                  const std::optional<std::vector<NamePair>>& explicit_pairs,
                                  const std::string& pairs_path = "", std::vector<std::string>* warnings = nullptr);

// " (did you mean 'eyeBlink_L'?)" for the candidate nearest to a name that is
// none of them: one that is the same expression in another spelling
// (canonical_name: eyeBlinkLeft for eyeBlink_L), else one a typo away
// (host/core/edit_distance.h); "" when none is near.
std::string did_you_mean_shape(const std::string& name, const std::vector<std::string>& candidates);

// The pairs whose target shapes are all in the target (the possible examples).
std::vector<NamePair> pairs_in_target(const std::vector<NamePair>& names);

}  // namespace keysmith
