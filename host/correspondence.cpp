#include "host/correspondence.h"

#include "host/errors.h"

namespace keysmith {

Eigen::MatrixXd Correspondence::align(const Eigen::MatrixXd& X) const {
  return (((scale * rotation) * X.transpose()).colwise() + translation).transpose();
}

Eigen::MatrixXd Correspondence::carry_displacement(const Eigen::MatrixXd& D) const {
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(vertex_source.rows(), 3);
  for (Eigen::Index v = 0; v < vertex_source.rows(); ++v)
    for (int k = 0; k < 3; ++k)
      if (vertex_weight(v, k) != 0.0) out.row(v) += vertex_weight(v, k) * D.row(vertex_source(v, k));
  return out;
}

Correspondence identity_correspondence(const Eigen::MatrixXi& source_F, int source_vertex_count,
                                       const RestFrames& source_rest, const RestFrames& target_rest,
                                       const Eigen::MatrixXi& target_F_file,
                                       const Eigen::VectorXi& target_representative,
                                       const std::string& source_path, const std::string& target_path) {
  const int target_vertex_count = static_cast<int>(target_representative.size());
  if (source_F.rows() != target_F_file.rows() || source_F != target_F_file ||
      source_vertex_count < target_representative.maxCoeff() + 1)
    throw InputError(source_path + ": topology differs from " + target_path + " (" +
                     std::to_string(source_vertex_count) + " vertices / " + std::to_string(source_F.rows()) +
                     " triangles against " + std::to_string(target_F_file.rows()) +
                     " triangles); characters of different topology need --markers");
  Correspondence c;
  std::vector<int> rows;
  for (Eigen::Index i = 0; i < source_F.rows(); ++i)
    if (source_rest.valid[static_cast<size_t>(i)] && target_rest.valid[static_cast<size_t>(i)]) rows.push_back(static_cast<int>(i));
  c.pairs.source = Eigen::Map<Eigen::VectorXi>(rows.data(), static_cast<Eigen::Index>(rows.size()));
  c.pairs.target = c.pairs.source;
  index_pair_vertices(c.pairs, target_rest.F, target_vertex_count);
  c.vertex_source.setZero(target_vertex_count, 3);
  c.vertex_weight.setZero(target_vertex_count, 3);
  c.vertex_source.col(0) = target_representative;
  c.vertex_weight.col(0).setOnes();
  return c;
}

}  // namespace keysmith
