// Error heat maps: each vertex coloured by its distance to the same vertex of
// a reference shape, in % of the reference neutral's bounding-box diagonal
// (the unit of evaluate.h), and the colour bar that gives the scale. Split
// maps also tell how a vertex is off (evaluate's "short"): cool where the
// shape moves it less far than the reference does, motion it lacks, warm
// where it moves it farther, an overshoot.
#pragma once

#include <Eigen/Core>

#include "host/render/image.h"
#include "host/render/text.h"

namespace keysmith {

// How a heat map colours a vertex: by its distance alone, or split by
// whether the shape falls short of the reference's motion there or goes
// beyond it.
enum class HeatMode { distance, split };

// |X_v - R_v| / diagonal * 100 per vertex (#V). X and R are #V x 3.
Eigen::VectorXd vertex_distance_percent(const Eigen::MatrixXd& X, const Eigen::MatrixXd& R, double diagonal);

// The split map's value: vertex_distance_percent, negative where the shape
// moves the vertex less far from its neutral X0 than the reference moves it
// from R0 (|X_v - X0_v| < |R_v - R0_v|).
Eigen::VectorXd signed_distance_percent(const Eigen::MatrixXd& X, const Eigen::MatrixXd& X0, const Eigen::MatrixXd& R,
                                        const Eigen::MatrixXd& R0, double diagonal);

// The colour of t in [0, 1] (clamped), sRGB. t = 0 is the renderer's clay
// grey, so a vertex where the result matches looks like a plain render; then
// pale yellow, orange, red, and a dark magenta at the top of the scale, which
// stay apart from each other under shading.
Rgba heat_color(double t);

// The cool counterpart of heat_color for the split map's short side: clay
// grey at 0, then pale cyan, blue and a dark indigo at the top.
Rgba cool_color(double t);

// Per-vertex sRGB colours (#V x 3) of `percent` on a scale of 0..max_percent;
// negative values (a split map's short side) in the cool ramp.
Eigen::MatrixXf heat_colors(const Eigen::VectorXd& percent, double max_percent);

// The smallest of 1, 2, 2.5, 5 x 10^k that is >= x (x > 0): a scale top that
// reads well on a colour bar. 0 for x <= 0.
double nice_ceiling(double x);

// A horizontal colour bar, `width` wide, with labelled ticks at short numbers
// from 0 to max_percent (0, 0.05, ... 0.25) and the caption "distance to <what>, % of bounding-box diagonal";
// drawn on `background` (sRGB). HeatMode::split: the cool scale on the left,
// from max_percent down to 0 in the middle, the warm one on the right, and
// the caption says which side is which.
Image color_bar(int width, double max_percent, const std::string& what, const Rgba& background,
                HeatMode mode = HeatMode::distance);

}  // namespace keysmith
