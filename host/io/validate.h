// The checks every reader of blendshape sets applies (glTF, OBJ, memory,
// the public Blendshapes), with the one wording their errors share:
// InputError "<file>: <cause>".
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "host/core/mesh.h"

namespace keysmith {

// The checks every reader applies before returning: at least one triangle,
// triangle indices in range, finite coordinates within kMaxCoordinate, not
// every triangle degenerate, every shape with the
// neutral's vertex count, names unique and non-empty. Throws InputError
// "<path>: <cause>" on the first violation.
void validate_blendshape_set(const BlendshapeSet& set, const std::string& path);

// The same checks in the pieces a reader that streams its shapes applies:
// the neutral (3 columns each, at least one triangle, indices in range,
// finite coordinates) and the names (each non-empty, no two equal) when a
// source is opened, and each shape (#V x 3, finite) when it is read. The
// messages are validate_blendshape_set's, e.g. "<path>: shape 3 'smile'
// vertex 7 has a non-finite coordinate".
void validate_neutral(const Mesh& neutral, const std::string& path);
void validate_shape_names(const std::vector<std::string>& names, const std::string& path);
void validate_shape(const Eigen::MatrixXd& S, Eigen::Index vertex_count, int k, const std::string& name,
                    const std::string& path);

// Magnitudes an input may have. A neutral coordinate beyond kMaxCoordinate
// (in the file's units) is refused: no face is a million kilometres across,
// and float32 outputs hold nothing useful there. An expression that moves a
// vertex more than kMaxMotion times the neutral's bounding-box diagonal is
// refused as that one shape's failure: nothing a face does comes close, and
// such a value (1e36 in a damaged file) would overflow the float32 kernels.
inline constexpr double kMaxCoordinate = 1e9;
inline constexpr double kMaxMotion = 100.0;

// What a reader checks of an expression it read: validate_shape, then the
// motion bound ("<path>: shape 3 'smile' vertex 7 moves 1e+36, beyond 100
// times the neutral's diagonal (a magnitude no expression has)").
// `neutral_diagonal` is bounding_box_diagonal(neutral.V), which a source
// computes once, not per shape.
void validate_expression(const Eigen::MatrixXd& S, const Mesh& neutral, double neutral_diagonal, int k,
                         const std::string& name, const std::string& path);

}  // namespace keysmith
