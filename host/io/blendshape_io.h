// Reading and writing blendshape sets: glTF 2.0 (.glb/.gltf) and OBJ folders.
// All readers validate what they return (finite coordinates, indices in range,
// every shape with the neutral's vertex count, unique names) and throw
// InputError with "<file>: <cause>" otherwise.
#pragma once

#include <string>
#include <vector>

#include "host/core/mesh.h"

namespace keysmith {

// glTF 2.0 binary or JSON. Reads one mesh (`mesh`, else the only one, else
// the only one with morph targets: open_shape_source), through its node's
// transform: its primitives (mode 4) are concatenated; morph target POSITION
// deltas (dense or sparse accessors) are added to the neutral. Names come from mesh.extras.targetNames, else the
// first primitive's extras.targetNames, else "target_<k>". Every shape of
// open_gltf_source (shape_source.h), read into memory: for sets too large to
// hold, read the source shape by shape instead.
BlendshapeSet read_gltf(const std::string& path, const std::string& mesh = "");

// Writes a GLB: the neutral and one morph target per shape, named in
// mesh.extras.targetNames. Each delta is stored as a sparse accessor where that
// is smaller than dense. Written to a temporary file beside `path` and renamed,
// so a failure never leaves a half-written file. Throws InputError when the
// set is invalid (validate_blendshape_set) or the file cannot be written. One
// GlbWriter (glb_writer.h) fed every shape.
void write_glb(const BlendshapeSet& set, const std::string& path);

// An OBJ folder: `Neutral.obj` and one `<name>.obj` per expression with the
// same vertex order. Quads and n-gons are triangulated as a fan (a,b,c),(a,c,d)...
BlendshapeSet read_obj_folder(const std::string& folder);
// Writes `Neutral.obj` and `<name>.obj` per shape into `folder` (created).
void write_obj_folder(const BlendshapeSet& set, const std::string& folder);
// One OBJ file: `V` (every coordinate in its shortest form that reads back
// exactly) and the triangles `F`. Throws InputError "<path>: cannot write: ...".
void write_obj(const std::string& path, const Eigen::MatrixXd& V, const Eigen::MatrixXi& F);

// Dispatches on the path: a directory is an OBJ folder, `.glb`/`.gltf` glTF.
// `mesh` chooses among a glTF file's meshes (open_shape_source).
BlendshapeSet read_blendshape_set(const std::string& path, const std::string& mesh = "");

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
