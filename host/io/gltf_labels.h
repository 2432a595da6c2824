// Integer labels stored per vertex in a glTF file, as an application-specific
// primitive attribute (glTF 2.0 reserves attribute names that start with `_`
// for applications), e.g. painted region labels in `_REGION`.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>

namespace keysmith {

// Reads attribute `attribute` of every primitive of the first mesh, in
// read_gltf's vertex order (primitives concatenated), as #V labels >= 0.
// Returns nullopt when no primitive has the attribute. Accepted accessors:
// SCALAR of unsigned byte, unsigned short or unsigned int, or float holding
// whole numbers; dense or sparse. Throws InputError "<path>: <cause>" when the
// file cannot be read, the accessor is normalized, of another type, or its
// count differs from its primitive's POSITION count, when only some primitives
// have the attribute, and when a label is not a whole number in 0..INT_MAX
// (naming the vertex).
std::optional<Eigen::VectorXi> read_gltf_vertex_labels(const std::string& path, const std::string& attribute);

}  // namespace keysmith
