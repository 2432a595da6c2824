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
  std::string source;                // source expression name
  std::vector<std::string> target;   // one target shape, or the parts of an `A+B` split
  int line = 0;                      // line in the pairs file; 0 when not read from one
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
// `target_names`: from `explicit_pairs` when given (a listed target name that
// does not exist is an InputError naming `pairs_path`), else by name matching.
// Returns one entry per source name that found a partner, in source order.
std::vector<NamePair> match_names(const std::vector<std::string>& source_names,
                                  const std::vector<std::string>& target_names,
                                  const std::optional<std::vector<NamePair>>& explicit_pairs,
                                  const std::string& pairs_path = "");

}  // namespace keysmith
