// The training set (docs/method.md §2): which target shapes are the artist's
// examples, each paired with its source expression, plus the mirrored
// examples made from one-sided ones (eyeBlink_L reflected through the
// target's mirror map stands for eyeBlink_R when that has no example); then
// the character's mapping per example and triangle,
//   f_M = T_M S_M^-1 = R_M Y_M,
// with S_M = J(T0 -> s_M) of the plain transfer s_M and T_M = J(T0 -> t_M) of
// the artist's shape, polar-decomposed once (§4).
#pragma once

#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "compute/kernels.h"
#include "host/core/mesh.h"
#include "host/io/pairs.h"
#include "host/io/shape_source.h"
#include "host/method/stage_clock.h"
#include "host/method/target_model.h"
#include "host/method/transfer.h"

namespace keysmith {

// What a mirrored example is used for.
enum class MirrorUse {
  off,        // no mirrored examples
  own_shape,  // only as its own expression's result (the default: it cannot
              // change any other shape's blend, EVALUATION.md)
  blend,      // also as one more example in every other shape's blend
};
MirrorUse parse_mirror_use(const std::string& name);  // "off" | "own" | "blend"; throws std::invalid_argument
const char* to_string(MirrorUse use);

struct TrainingExample {
  int source_index = -1;      // the source expression it is an example of
  std::string name;           // output name: the target's, or for a split pair (A+B) the source's
  Eigen::MatrixXd t_file;     // the artist's shape t_M in the target file's vertex order
  Eigen::MatrixXd t;          // the same on welded vertices
  std::string mirrored_from;  // a mirrored example: the example it reflects; empty for the artist's own
  bool mirrored() const { return !mirrored_from.empty(); }
};

struct TrainingSet {
  // In the target file's morph-target order, mirrored examples after the
  // artist's: the order of the weights' columns and of the report. The
  // blend itself (§4) does not depend on it.
  std::vector<TrainingExample> examples;
  // Which examples a shape's blend may use: all, or with MirrorUse::own_shape
  // (and off) only the artist's.
  std::vector<int> blended;
  // The mirror map's residual (fractions of the diagonal; NaN when no mirror
  // map was needed) and each mirrored pair (example -> mirrored example).
  double mirror_residual_mean = std::numeric_limits<double>::quiet_NaN();
  double mirror_residual_p95 = std::numeric_limits<double>::quiet_NaN();
  std::vector<std::pair<std::string, std::string>> mirrored;
  std::vector<std::string> notes;

  int size() const { return static_cast<int>(examples.size()); }
  // The example of source expression `source_index`, or -1.
  int example_of(int source_index) const;
  std::vector<std::string> names() const;
};

// Mirrored examples need a target that is symmetric: when 5% of its vertices
// reflect to more than 1% of the diagonal from the surface (3 mm on a 30 cm
// head), the mirror image is not that character's other side.
inline constexpr double kMirrorMaxResidual = 0.01;

// The examples: every target shape paired in `names` with a source expression,
// or those `wanted` names (source or target names; one that names no pair is an
// InputError naming `target_path`), then the mirrored ones per `mirror`.
// Throws InputError when no target shape matches a source expression.
TrainingSet select_training_set(const ShapeSource& source, const BlendshapeSet& target, const std::string& target_path,
                                const std::vector<NamePair>& names, const TargetModel& model,
                                const std::vector<std::string>& wanted, MirrorUse mirror, StageClock& clock);

struct TrainedMappings {
  std::vector<Eigen::MatrixXd> s;  // s_M: plain transfer of each example's source expression (welded)
  std::vector<Eigen::MatrixXd> B;  // s_M - T0: the example displacements the region weights blend (§3)
  std::vector<Eigen::MatrixXd> E;  // t_M - s_M: each example's correction, which the anchor blends (§5)
  MappingDecomposition maps;       // f_M = R_M Y_M per triangle, as q(R) and log Y
  std::vector<std::string> notes;  // examples with inverted or degenerate mappings
};

// Transfers each example's source expression (read from `source`), forms f_M
// against the artist's shape and decomposes it, on `backend`; without
// `decompose` (the amplitude alone needs only s_M) `maps` stays empty.
TrainedMappings train_mappings(const TrainingSet& set, const ShapeSource& source, DeformationTransfer& transfer,
                               const TargetModel& model, KernelBackend& backend, StageClock& clock,
                               bool decompose = true);

}  // namespace keysmith
