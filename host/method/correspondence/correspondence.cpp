#include "host/method/correspondence/correspondence.h"

#include "host/core/errors.h"
#include "host/method/correspondence/similarity.h"

namespace keysmith {

Eigen::MatrixXd Correspondence::align(const Eigen::MatrixXd& X) const {
  return (((scale * rotation) * X.transpose()).colwise() + translation).transpose();
}

Correspondence identity_correspondence(const Mesh& source, const Mesh& target, const std::string& source_path,
                                       const std::string& target_path) {
  const Eigen::MatrixXi &source_F = source.F, &target_F = target.F;
  const int source_vertex_count = static_cast<int>(source.V.rows()),
            target_vertex_count = static_cast<int>(target.V.rows());
  if (source_vertex_count != target_vertex_count || source_F.rows() != target_F.rows() || source_F != target_F)
    throw InputError(source_path + ": topology differs from " + target_path + " (" +
                     std::to_string(source_vertex_count) + " vertices / " + std::to_string(source_F.rows()) +
                     " triangles against " + std::to_string(target_vertex_count) + " / " +
                     std::to_string(target_F.rows()) + "); characters of different topology need --markers");
  Correspondence c;
  c.source_triangle = Eigen::VectorXi::LinSpaced(source_F.rows(), 0, static_cast<int>(source_F.rows()) - 1);
  c.target_triangle = c.source_triangle;
  c.vertex_source.setZero(target_vertex_count, 3);
  c.vertex_weight.setZero(target_vertex_count, 3);
  c.vertex_source.col(0) = Eigen::VectorXi::LinSpaced(target_vertex_count, 0, target_vertex_count - 1);
  c.vertex_weight.col(0).setOnes();
  // Every vertex is a marker. Meshes whose vertices lie on a line have no
  // frame to fit (and no triangle to transfer): they keep the identity.
  try {
    const Similarity fit = fit_similarity(source.V, target.V, source_path).transform;
    c.scale = fit.scale, c.rotation = fit.rotation, c.translation = fit.translation;
  } catch (const InputError&) {}
  return c;
}

TrianglePairs energy_rows(const Correspondence& c, const RestFrames& source_rest, const RestFrames& target_rest,
                          int vertex_count, int keep_rest_source) {
  std::vector<int> source, target;
  for (Eigen::Index p = 0; p < c.source_triangle.size(); ++p) {
    const int i = c.target_triangle(p);
    int j = c.source_triangle(p);
    if (j == Correspondence::kKeepRest) {
      if (keep_rest_source < 0) continue;
      j = keep_rest_source;
    }
    if (source_rest.valid[static_cast<size_t>(j)] && target_rest.valid[static_cast<size_t>(i)])
      source.push_back(j), target.push_back(i);
  }
  TrianglePairs pairs;
  pairs.source = Eigen::Map<Eigen::VectorXi>(source.data(), static_cast<Eigen::Index>(source.size()));
  pairs.target = Eigen::Map<Eigen::VectorXi>(target.data(), static_cast<Eigen::Index>(target.size()));
  index_pair_vertices(pairs, target_rest.F, vertex_count);
  return pairs;
}

}  // namespace keysmith
