#include "host/method/correspondence/similarity.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "host/core/errors.h"

namespace keysmith {
namespace {

// Second over first singular value of the centred points: 0 on a line.
double line_ratio(const Eigen::MatrixXd& P) {
  const Eigen::MatrixXd centred = P.rowwise() - P.colwise().mean();
  const Eigen::Vector3d s = Eigen::JacobiSVD<Eigen::MatrixXd>(centred).singularValues();
  return s(0) > 0 ? s(1) / s(0) : 0.0;
}

}  // namespace

Eigen::MatrixXd Similarity::apply(const Eigen::MatrixXd& X) const {
  return (((scale * rotation) * X.transpose()).colwise() + translation).transpose();
}

SimilarityFit fit_similarity(const Eigen::MatrixXd& source_points, const Eigen::MatrixXd& target_points,
                             const std::string& path) {
  const Eigen::Index n = source_points.rows();
  if (n < 3)
    throw InputError(path + ": " + std::to_string(n) + " marker pair" + (n == 1 ? "" : "s") +
                     "; the alignment needs at least 3 that do not lie on a line");
  for (const auto& [P, side] : {std::pair{&source_points, "source"}, std::pair{&target_points, "target"}}) {
    const double ratio = line_ratio(*P);
    if (!(ratio >= kLineRatio))
      throw InputError(path + ": the " + std::to_string(n) + " markers lie (nearly) on a line on the " + side +
                       " (spread across it " + std::to_string(100.0 * ratio) +
                       "% of the spread along it); the alignment needs markers that span a plane");
  }
  // Eigen::umeyama with scaling: rotation (det +1, reflections excluded), uniform scale, translation.
  const Eigen::Matrix4d T = Eigen::umeyama(source_points.transpose(), target_points.transpose(), true);
  SimilarityFit fit;
  const Eigen::Matrix3d sR = T.topLeftCorner<3, 3>();
  fit.transform.scale = std::cbrt(sR.determinant());
  fit.transform.rotation = sR / fit.transform.scale;
  fit.transform.translation = T.topRightCorner<3, 1>();
  fit.residual = (fit.transform.apply(source_points) - target_points).rowwise().norm();
  const double cos_angle = std::clamp(0.5 * (fit.transform.rotation.trace() - 1.0), -1.0, 1.0);
  fit.rotation_degrees = std::acos(cos_angle) * 180.0 / std::numbers::pi;
  return fit;
}

SimilarityFit fit_marker_similarity(const Eigen::MatrixXd& source_V, const Eigen::MatrixXd& target_V,
                                    const std::vector<Marker>& markers, const std::string& path) {
  const Eigen::Index n = static_cast<Eigen::Index>(markers.size());
  Eigen::MatrixXd S(n, 3), T(n, 3);
  for (Eigen::Index k = 0; k < n; ++k) {
    S.row(k) = source_V.row(markers[static_cast<size_t>(k)].source_vertex);
    T.row(k) = target_V.row(markers[static_cast<size_t>(k)].target_vertex);
  }
  return fit_similarity(S, T, path);
}

}  // namespace keysmith
