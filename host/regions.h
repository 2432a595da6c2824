// Region labels on the target: which blend weights (METHOD.md §3) a triangle uses.
#pragma once

#include <Eigen/Core>
#include <string>

namespace keysmith {

struct Regions {
  Eigen::VectorXi triangle_region;  // #F, values 0..count-1
  int count = 1;
  std::string source;  // where the labels came from, for the report
};

// One region holding every triangle ("whole mesh, one region").
Regions single_region(int triangle_count);

// Reads a text file of integers, one per line (`#` comments allowed), with
// either one label per triangle or one per vertex. Per-vertex labels become
// per-triangle by majority of the triangle's three vertices (ties: the label of
// its first vertex). Labels are renumbered 0..count-1 in increasing order.
// Throws InputError naming the file when the count matches neither.
Regions read_regions(const std::string& path, const Eigen::MatrixXi& F, int vertex_count);

}  // namespace keysmith
