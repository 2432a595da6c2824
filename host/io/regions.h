// Region labels on the target: which blend weights (docs/method.md §3) a triangle uses.
#pragma once

#include <Eigen/Core>
#include <string>
#include <string_view>

namespace keysmith {

struct Regions {
  Eigen::VectorXi triangle_region;  // #F, values 0..count-1
  int count = 1;
  std::string source;  // where the labels came from, for the report
};

// The glTF vertex attribute that holds painted region labels (glTF 2.0 leaves
// attribute names starting with `_` to applications).
inline constexpr std::string_view kPaintedRegionAttribute = "_REGION";

// Throws InputError "<regions.source>: N region labels for M <mesh> triangles"
// unless `regions` labels exactly `triangle_count` triangles, each with a
// label in 0..count-1. `mesh` names the labelled mesh ("target", "source").
void check_region_count(const Regions& regions, Eigen::Index triangle_count, const std::string& mesh);

// One region holding every triangle ("whole mesh, one region").
Regions single_region(int triangle_count);

// Labels from a file, one per triangle or one per vertex. Per-vertex labels
// become per-triangle by majority of the triangle's three vertices (ties: the
// label of its first vertex). Labels are renumbered 0..count-1 in increasing
// order. Two kinds of file, told apart by the extension:
//  - `.glb`/`.gltf` (any case): per-vertex labels painted on a mesh, the
//    primitive attribute kPaintedRegionAttribute (read_gltf_vertex_labels),
//    #V = vertex_count of them; `source` is "painted labels (_REGION of FILE)".
//  - anything else: text, one integer per line (`#` comments allowed), #F or
//    #V of them; `source` is the path.
// Throws InputError naming the file when it cannot be read, a label is not an
// integer (>= 0 in glTF), the glTF file has no such attribute, or the count
// matches neither.
Regions read_regions(const std::string& path, const Eigen::MatrixXi& F, int vertex_count);

}  // namespace keysmith
