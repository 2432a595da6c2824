// Per-vertex amplitude (docs/method.md, "Amplitude"): how far the artist's
// examples move each part of the target against how far plain transfer moves
// it, learned once per training set and applied to every other shape's
// displacement. A character's shapes differ from its source's in amplitude
// more than in pattern: on the validation halves of the shared pairs this
// scale, applied to plain transfer, came closer to the artist's held-out
// shapes by every measure (where the reference moves, the relative L2 error,
// the drift of the still vertices) than any blend of per-triangle mappings
// (EVALUATION.md, "How the defaults were chosen").
//
// With s_m the plain transfer's and a_m the artist's displacement of example
// m at vertex v (the artist's own examples; mirrored ones are reflections of
// them):
//   num_v = sum_m <a_m, s_m>(v),  den_v = sum_m |s_m(v)|^2
//   N_v, D_v = num and den diffused over the surface with a kernel of width
//              sigma = 0.1 diagonal (one implicit heat step)
//   beta_v   = (N_v + k2) / (D_v + k2),     k2 = mean over v of D_v
//   alpha_v  = clamp((num_v + k beta_v) / (den_v + k), 0, 3),   k = mean of den_v
// alpha_v is the least-squares scale of the transfer onto the artist's shapes
// at v, shrunk toward the scale of the examples around v (beta), and that in
// turn toward 1 (plain transfer's amplitude) where no example moves the
// neighbourhood: a vertex only a few examples move barely takes an amplitude
// from them, one that none moves keeps the transfer's.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace keysmith {

// What the retarget learns from the examples and applies to each shape.
enum class Correction {
  amplitude,  // the plain transfer, each vertex's displacement scaled by alpha_v (the default)
  mapping,    // the paper's per-triangle mappings blended per region (§2-§5)
  both,       // the mappings, then the amplitude
};
Correction parse_correction(const std::string& name);  // "amplitude" | "mapping" | "both"; throws std::invalid_argument
const char* to_string(Correction correction);
inline bool uses_mapping(Correction c) { return c != Correction::amplitude; }
inline bool uses_amplitude(Correction c) { return c != Correction::mapping; }

// The width of the neighbourhood prior's kernel (beta), times the diagonal:
// 0.05, 0.1, 0.2 and 0.4 scored 0.955, 0.952, 0.951 and 0.955 of plain
// transfer where the reference moves, over the four validation halves; 0.1
// has fewer shapes more than 10% worse on the spike half than 0.2
// (EVALUATION.md, "How the defaults were chosen").
inline constexpr double kAmplitudeNeighbourhood = 0.1;
// The scale is bounded: an artist's shape moving opposite to the transfer
// gives no negative amplitude, and a vertex is never sent more than three
// times as far as the transfer sends it (ShapeResult::overshoot's limit).
inline constexpr double kAmplitudeMax = 3.0;

struct AmplitudeModel {
  Eigen::VectorXd alpha;  // per (welded) vertex
  double global = 1.0;    // the examples' least-squares scale over every vertex, for the note
};

// `V0`, `F` the target's rest positions and triangles (welded), `diagonal`
// its size (TargetModel::diagonal, which turns with the character);
// `transferred` s_m - T0 and `artist` t_m - T0 (#V x 3 each, the same
// examples in the same order).
AmplitudeModel build_amplitude_model(const Eigen::MatrixXd& V0, const Eigen::MatrixXi& F, double diagonal,
                                     const std::vector<Eigen::MatrixXd>& transferred,
                                     const std::vector<Eigen::MatrixXd>& artist);

// D (#V x 3 displacements) with each vertex's row scaled by alpha.
void apply_amplitude(const AmplitudeModel& model, Eigen::MatrixXd& D);

}  // namespace keysmith
