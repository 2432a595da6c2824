// Scoring results against the artist's shapes: per shape, the per-vertex
// distance to the reference over the vertices that move in either, in % of
// the reference neutral's bounding-box diagonal; optionally per face region;
// triangles the result turns inside out; and, for blinks and mouth-closing
// shapes, how far the lids or lips stay apart where the artist closed them
// (docs/evaluate.md).
#pragma once

#include <array>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "host/core/mesh.h"
#include "host/io/pairs.h"
#include "host/io/regions.h"

namespace keysmith {

// Vertex pairs (a, b), 0-based, whose distance measures a contact: an upper
// and a lower eyelid vertex, an upper and a lower lip vertex.
using ContactPairs = std::vector<std::array<int, 2>>;
// Contact pairs by shape name (a result name, or the reference name, "A+B"
// for a split one).
using ContactMap = std::map<std::string, ContactPairs>;

struct RegionScore {
  int region = 0;   // label, 0..Regions::count-1
  int moving = 0;   // moving vertices of the shape that belong to the region
  double mean = 0;  // % of the diagonal, over those vertices
};

struct RegionSummary {
  int region = 0;
  int shapes = 0;   // scored shapes in which the region has moving vertices
  double mean = 0;  // mean over those shapes of RegionScore::mean
};

struct ContactGap {
  std::string kind;  // "blink", "closing", or "given" (named only by EvaluateOptions::contacts)
  // False when the shape is a contact shape but no vertex pair qualified (the
  // artist's shape closes nothing); the distances are then 0.
  bool measured = false;
  ContactPairs pairs;
  double result = 0, reference = 0;                  // mean pair distance, % of the diagonal
  double gap() const { return result - reference; }  // > 0: open where the artist closed
};

// A vertex this far from the artist's, in % of the diagonal, is a spike: on a
// 30 cm head 9 mm, past anything a blend's imprecision gives and where an
// artist rejects a shape at first sight, however good its mean.
inline constexpr double kFarVertexPercent = 3.0;

struct ShapeScore {
  std::string name;                   // result shape
  std::string reference;              // reference shape(s), "A+B" for a split one
  int moving = 0;                     // vertices that move in the result or the reference
  double mean = 0, p95 = 0, max = 0;  // % of the diagonal, over the moving vertices
  int far = 0;                        // moving vertices more than kFarVertexPercent off
  // Of those, the ones the result displaces less than the artist's shape does:
  // motion the result lacks there (the source does not make it, and no
  // example carries it). The other far - far_short vertices the result sends
  // farther than the artist's: a spike the solve made, or a source that moves
  // much more than the target's artist. The two call for different cures.
  int far_short = 0;
  // Drift: the mean error, % of the diagonal, of the vertices the reference
  // holds still (moving by at most the threshold). The mean over moving
  // vertices cannot see a result that slides its still part by just under the
  // threshold; this can. Users notice a forehead that moves under jawOpen.
  double drift = 0;
  // The mean error, % of the diagonal, over the vertices the reference moves
  // (by more than the threshold): a set the result cannot change. The mean
  // over moving vertices counts every vertex the result moves too, so a
  // result that moves still vertices a little more than the threshold adds
  // vertices of small error and lowers its own mean; this one it raises.
  double reference_moving_mean = 0;
  // Over all vertices, displacements from the neutral (the result's R, the
  // reference's A): the relative L2 error ||R - A|| / ||A|| in % (0 where the
  // reference does not move), the scale s = <R, A> / <R, R> that best fits
  // R to A (1 where the result does not move; below 1: the result overshoots
  // the artist's amplitude) and the error after it, ||s R - A|| / ||A|| in %:
  // what remains once the amplitude is the artist's, the pattern. The norms
  // themselves, in units of the diagonal, pool over shapes.
  double relative_l2 = 0, best_scale = 1, scaled_relative_l2 = 0;
  double error_norm = 0, reference_norm = 0;
  // Triangles whose normal points against the reference neutral's normal of
  // the same triangle, in the result and in the reference shape.
  int flipped = 0, reference_flipped = 0;
  // With EvaluateOptions::regions: the regions with moving vertices, by label.
  std::vector<RegionScore> regions;
  // Blink and mouth-closing shapes (and those EvaluateOptions::contacts names).
  std::optional<ContactGap> contact;
  // A combination of result shapes ("jawOpen+mouthClose", EvaluateOptions::
  // combinations), scored like a shape but not part of mean_of_means().
  bool combination = false;
};

struct Evaluation {
  std::vector<ShapeScore> shapes;
  std::vector<std::string> unmatched;  // result shapes with no reference shape
  double diagonal = 0;                 // of the reference neutral
  double moving_threshold = 0;         // fraction of the diagonal
  // With EvaluateOptions::regions: every region, by label.
  std::vector<RegionSummary> regions;
  // Keys of EvaluateOptions::contacts that no scored shape used.
  std::vector<std::string> unused_contacts;
  // Combinations asked for whose parts are not all in the result and the reference.
  std::vector<std::string> unmatched_combinations;
  double mean_of_means() const;  // over the shapes that are not combinations, % of the diagonal
  double mean_drift() const;     // ShapeScore::drift over the same shapes
  // ShapeScore::reference_moving_mean over the same shapes.
  double mean_of_reference_moving_means() const;
  // ShapeScore::relative_l2, best_scale and scaled_relative_l2 over the scored
  // shapes the reference moves; and the relative L2 pooled over them,
  // sqrt(sum ||R - A||^2 / sum ||A||^2), in %.
  double mean_relative_l2() const;
  double mean_best_scale() const;
  double mean_scaled_relative_l2() const;
  double pooled_relative_l2() const;
  int scored_count() const;  // shapes that are not combinations
  // The worst vertex of the scored shapes (% of the diagonal) and its shape
  // ("" when none is scored); how many scored shapes have a far vertex.
  double worst_vertex() const;
  std::string worst_shape() const;
  int far_shape_count() const;
  // Far vertices over the scored shapes, and how many of them are short
  // (ShapeScore::far_short).
  int far_vertex_count() const;
  int far_short_count() const;

 private:
  double mean_over_scored(double ShapeScore::*field) const;  // that field's mean over the non-combinations
  int sum_over_scored(int ShapeScore::*field) const;         // that field's sum over the non-combinations
};

// The scored shapes of `result` whose mean error exceeds `factor` times the
// same shape's in `baseline` (by name; shapes the baseline lacks or scores 0
// are skipped), with that ratio, the worst first: "no shape more than 10%
// worse than plain transfer" is factor 1.1. `score` picks the mean compared:
// ShapeScore::mean, or ShapeScore::reference_moving_mean (where the reference
// moves).
std::vector<std::pair<std::string, double>> shapes_worse_than(const Evaluation& result, const Evaluation& baseline,
                                                              double factor,
                                                              double ShapeScore::*score = &ShapeScore::mean);

struct EvaluateOptions {
  // A vertex "moves" when it is displaced by more than this fraction of the
  // diagonal in the result or in the reference: 1e-3 (0.3 mm on a 30 cm head)
  // is above scan noise and float32 rounding, below any visible motion.
  double moving_threshold = 1e-3;
  // Not scored: result shapes of these names, or whose reference shapes all
  // have these names (the training examples).
  std::vector<std::string> exclude;
  // Region labels on the reference neutral's triangles; null: no per-region
  // scores. Not owned; must outlive the call.
  const Regions* regions = nullptr;
  // Which shapes are blinks / mouth-closing shapes (matched against the
  // result name, the reference name and each of its parts). Absent: by name,
  // is_blink_name / is_closing_name of the reference name.
  std::optional<std::vector<std::string>> blink_shapes, closing_shapes;
  // Contact pairs for these shapes are used as given instead of being found
  // (an empty list: the shape has no contact). With contacts_only (a
  // --contacts file), only these shapes are measured.
  ContactMap contacts;
  bool contacts_only = false;
  // Sums of result shapes scored together ("jawOpen+mouthClose": both
  // displacements added, in the result and in the reference), after the
  // shapes. Absent: jawOpen+mouthClose where both exist (ARKit's mouthClose is
  // a corrective for jawOpen); empty: none.
  std::optional<std::vector<std::string>> combinations;
};

// Matches each result shape to the reference by exact name, then through
// `pairs` (source -> target, for results named after the source), then by
// ARKit spelling. Throws InputError when the neutrals' vertex counts differ,
// the regions do not fit the reference's triangles, or a contact pair names a
// vertex the reference does not have.
Evaluation evaluate(const BlendshapeSet& result, const std::string& result_path, const BlendshapeSet& reference,
                    const std::string& reference_path, const std::optional<std::vector<NamePair>>& pairs,
                    const EvaluateOptions& options);

// The automatic choice of contact shapes, case-insensitive: a blink's name
// contains "blink"; a mouth-closing shape's contains "mouthclose" or
// "mouthpress", or is a closed-lips viseme (PP, mm, m, b, p, MBP, BMP,
// B_M_P, viseme_PP).
bool is_blink_name(const std::string& name);
bool is_closing_name(const std::string& name);

// Contact pairs the artist's shape `shape` closes, against `neutral` (both
// #V x 3): among the vertices the shape moves by more than 20% of its largest
// displacement, each vertex a pairs with the vertex b nearest to it in the
// shape among those whose neutral distance to a is at least 3 times their
// distance in the shape and more than 1% of `diagonal`; the (up to) 24 pairs
// that close the most (smallest shape-to-neutral distance ratio: the margins
// that meet) are kept, distinct in a and as unordered pairs. Empty when nothing qualifies.
ContactPairs find_contact_pairs(const Eigen::MatrixXd& neutral, const Eigen::MatrixXd& shape, double diagonal);

// Triangles of F whose normal in V points against their normal in V0
// (dot < 0); triangles degenerate in either are skipped.
int flipped_triangles(const Eigen::MatrixXd& V0, const Eigen::MatrixXd& V, const Eigen::MatrixXi& F);

// Reads a contacts file: `shape_name a b` per line (tabs or spaces; 0-based
// vertex indices; `#` comments; several lines per shape). Throws InputError
// "<path>: line N: ..." for a malformed line or an index outside
// 0..vertex_count-1, and "<path>: ..." when the file cannot be read.
ContactMap read_contacts(const std::string& path, int vertex_count);

}  // namespace keysmith
