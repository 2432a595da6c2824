// How the source maps onto the target (METHOD.md §1). Same-topology pairs use
// the identity; characters of different topology get a marker-driven
// correspondence (Sumner §5), which fills the same structure.
#pragma once

#include <Eigen/Core>
#include <string>

#include "compute/kernels.h"

namespace keysmith {

struct Correspondence {
  std::string kind = "identity";
  // Similarity that brings the source into the target's frame: x -> scale *
  // rotation * x + translation. Source shapes are aligned with it before their
  // gradients are taken, so gradients are expressed in the target's frame.
  double scale = 1.0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  // Energy rows: source triangle -> target triangle (target triangles in the
  // target file's order; the target's vertices may be welded).
  TrianglePairs pairs;
  // Where each (welded) target vertex sits on the aligned source, as up to three
  // source vertices with weights summing to 1: carries the source's own
  // displacement to the target, to anchor each result's translation.
  Eigen::MatrixXi vertex_source;  // #V(target) x 3
  Eigen::MatrixXd vertex_weight;  // #V(target) x 3

  Eigen::MatrixXd align(const Eigen::MatrixXd& source_positions) const;
  // The source displacement (aligned shape minus aligned neutral, #V(source) x
  // 3) carried to the target's vertices.
  Eigen::MatrixXd carry_displacement(const Eigen::MatrixXd& source_displacement) const;
};

// Identity correspondence of a source and target with the same triangles.
// `target_representative` maps each welded target vertex to its file vertex,
// which is also the source vertex. Rows use triangles valid in both rest
// frames. Throws InputError naming `source_path` when the topologies differ.
Correspondence identity_correspondence(const Eigen::MatrixXi& source_F, int source_vertex_count,
                                       const RestFrames& source_rest, const RestFrames& target_rest,
                                       const Eigen::MatrixXi& target_F_file,
                                       const Eigen::VectorXi& target_representative,
                                       const std::string& source_path, const std::string& target_path);

}  // namespace keysmith
