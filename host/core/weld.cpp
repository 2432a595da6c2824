#include "host/core/weld.h"

#include <array>
#include <map>

namespace keysmith {

Eigen::MatrixXd Weld::to_welded_positions(const Eigen::MatrixXd& X_file) const {
  Eigen::MatrixXd X(welded_count(), X_file.cols());
  for (int w = 0; w < welded_count(); ++w) X.row(w) = X_file.row(representative(w));
  return X;
}

Eigen::MatrixXd Weld::to_file_positions(const Eigen::MatrixXd& X_welded) const {
  Eigen::MatrixXd X(to_welded.size(), X_welded.cols());
  for (Eigen::Index v = 0; v < to_welded.size(); ++v) X.row(v) = X_welded.row(to_welded(v));
  return X;
}

Eigen::MatrixXi Weld::to_welded_faces(const Eigen::MatrixXi& F_file) const {
  Eigen::MatrixXi F(F_file.rows(), F_file.cols());
  for (Eigen::Index i = 0; i < F_file.rows(); ++i)
    for (Eigen::Index c = 0; c < F_file.cols(); ++c) F(i, c) = to_welded(F_file(i, c));
  return F;
}

Weld weld_coincident_vertices(const Eigen::MatrixXd& neutral, const std::vector<Eigen::MatrixXd>& shapes,
                              double tolerance) {
  const Eigen::Index n = neutral.rows();
  Weld weld;
  weld.to_welded.resize(n);
  std::vector<int> representative;
  // Exact neutral position -> welded vertices already created there.
  std::map<std::array<double, 3>, std::vector<int>> at;
  for (Eigen::Index v = 0; v < n; ++v) {
    auto& candidates = at[{neutral(v, 0), neutral(v, 1), neutral(v, 2)}];
    int found = -1;
    for (int w : candidates) {
      const int r = representative[static_cast<size_t>(w)];
      bool same = true;
      for (const Eigen::MatrixXd& X : shapes)
        if ((X.row(v) - X.row(r)).cwiseAbs().maxCoeff() > tolerance) {
          same = false;
          break;
        }
      if (same) {
        found = w;
        break;
      }
    }
    if (found < 0) {
      found = static_cast<int>(representative.size());
      representative.push_back(static_cast<int>(v));
      candidates.push_back(found);
    }
    weld.to_welded(v) = found;
  }
  weld.representative =
      Eigen::Map<Eigen::VectorXi>(representative.data(), static_cast<Eigen::Index>(representative.size()));
  return weld;
}

}  // namespace keysmith
