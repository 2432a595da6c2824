// OBJ folders: `Neutral.obj` and one `<name>.obj` per expression.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>

#include "host/core/mesh.h"
#include "host/io/shape_source.h"

namespace keysmith {

// An OBJ folder opened as a source (read_obj_folder documents the format):
// shape(k) parses `<name>.obj` and refuses one whose vertex count or faces
// differ from Neutral.obj ("<folder>/smile.obj: has 1219 vertices,
// Neutral.obj has 1220").
std::unique_ptr<ShapeSource> open_obj_folder_source(const std::string& folder);

// An OBJ folder: `Neutral.obj` and one `<name>.obj` per expression with the
// same vertex order. Quads and n-gons are triangulated as a fan (a,b,c),(a,c,d)...
BlendshapeSet read_obj_folder(const std::string& folder);
// Writes `Neutral.obj` and `<name>.obj` per shape into `folder` (created).
void write_obj_folder(const BlendshapeSet& set, const std::string& folder);
// One OBJ file: `V` (every coordinate in its shortest form that reads back
// exactly) and the triangles `F`. Throws InputError "<path>: cannot write: ...".
void write_obj(const std::string& path, const Eigen::MatrixXd& V, const Eigen::MatrixXi& F);

}  // namespace keysmith
