// How the source maps onto the target (docs/method.md §1). Same-topology pairs use
// the identity; characters of different topology get a marker-driven
// correspondence (Sumner §5), which fills the same structure. Everything here
// is in the files' own vertex and triangle numbering; the pipeline adapts it to
// the target's welded vertices.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "compute/kernels.h"
#include "host/core/mesh.h"

namespace keysmith {

struct Correspondence {
  std::string kind = "identity";
  // Similarity that brings the source into the target's frame: x -> scale *
  // rotation * x + translation. Source shapes are aligned with it before their
  // gradients are taken, so gradients are expressed in the target's frame.
  double scale = 1.0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  // Energy rows: row p asks target triangle target_triangle[p] to follow
  // source triangle source_triangle[p]. A target triangle may appear in several
  // rows (several source triangles), or in none (it then takes no gradient of
  // its own and follows its neighbours). kKeepRest as the source asks the
  // target triangle to keep its rest shape in every expression: a triangle no
  // source triangle lies near (a neck beyond the source's face, a mouth
  // socket behind its lips) bends smoothly with its neighbours instead of
  // copying a far, unlike source triangle.
  static constexpr int kKeepRest = -1;
  Eigen::VectorXi source_triangle;
  Eigen::VectorXi target_triangle;
  // Where each target vertex sits on the aligned source neutral, as up to three
  // source vertices with weights summing to 1 (a point on a source triangle):
  // carries the source's own displacement to the target, to anchor each
  // result's translation (DeformationTransfer::carry). A row of zero weights
  // means "no source point": that vertex is anchored to rest.
  Eigen::MatrixXi vertex_source;  // #V(target file) x 3
  Eigen::MatrixXd vertex_weight;  // #V(target file) x 3

  Eigen::MatrixXd align(const Eigen::MatrixXd& source_positions) const;
};

// Identity correspondence of a source and target with the same triangles,
// aligned by the similarity that best fits every source vertex to its target
// vertex (Umeyama): a target of the same topology in other units, turned or
// moved (by its node or in its vertices) gets the source's motion scaled and
// turned into its own frame, as a marker-aligned one does. Throws InputError
// naming `source_path` when the topologies differ.
Correspondence identity_correspondence(const Mesh& source, const Mesh& target, const std::string& source_path,
                                       const std::string& target_path);

// The energy rows of `c` for the kernels: rows whose source or target rest
// triangle is degenerate are dropped, kKeepRest rows take the source triangle
// `keep_rest_source` (one that never deforms; -1: such rows are dropped), and
// the vertex table is built over the target's (welded) triangles
// `target_rest.F` with `vertex_count` vertices.
TrianglePairs energy_rows(const Correspondence& c, const RestFrames& source_rest, const RestFrames& target_rest,
                          int vertex_count, int keep_rest_source = -1);

}  // namespace keysmith
