// The similarity (rotation, uniform scale, translation) that brings the
// source into the target's frame, fitted to the marker pairs (Umeyama 1991,
// least squares over the markers). Characters in other units, places or facing
// directions (MakeHuman in decimetres facing +Z, Godette in metres facing -Z)
// need no manual preparation: the fit finds the 180-degree turn and the
// decimetre-to-metre scale from the markers alone.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "host/core/mesh.h"
#include "host/io/markers.h"

namespace keysmith {

struct Similarity {
  double scale = 1.0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  // x -> scale * rotation * x + translation, row by row (#V x 3).
  Eigen::MatrixXd apply(const Eigen::MatrixXd& X) const;
};

struct SimilarityFit {
  Similarity transform;
  Eigen::VectorXd residual;     // per marker: |aligned source point - target point|, target units
  double rotation_degrees = 0;  // angle of the rotation
};

// Markers closer than this fraction of their own spread to a common line do
// not fix the rotation about that line: 1e-2 rejects exact and near lines
// while accepting any set of facial landmarks (a face's markers spread about
// as far across as along; even a midline-only set spans the sagittal plane).
inline constexpr double kLineRatio = 1e-2;

// Umeyama fit of target_points ~ transform(source_points), rows paired (n x 3
// each). Throws InputError "<path>: ..." for fewer than 3 pairs or pairs (nearly)
// on a line on either side.
SimilarityFit fit_similarity(const Eigen::MatrixXd& source_points, const Eigen::MatrixXd& target_points,
                             const std::string& path);

// The fit on the markers' vertices of the two neutrals.
SimilarityFit fit_marker_similarity(const Eigen::MatrixXd& source_V, const Eigen::MatrixXd& target_V,
                                    const std::vector<Marker>& markers, const std::string& path);

}  // namespace keysmith
