// Reading and writing blendshape sets, every format in one include: glTF 2.0
// (.glb/.gltf, gltf_io.h) and OBJ folders (obj_io.h), opened by path. All
// readers validate what they return (validate.h: finite coordinates, indices
// in range, every shape with the neutral's vertex count, unique names) and
// throw InputError with "<file>: <cause>" otherwise.
#pragma once

#include <memory>
#include <string>

#include "host/core/mesh.h"
#include "host/io/gltf_io.h"
#include "host/io/obj_io.h"
#include "host/io/shape_source.h"
#include "host/io/validate.h"

namespace keysmith {

// Opens a .glb/.gltf file or an OBJ folder (as read_blendshape_set does):
// everything but the shapes' data is read and checked now (structure,
// accessor bounds, counts, names), so a malformed file is refused before any
// work; each shape's data is read from the file when asked for. Throws
// InputError "<path>: <cause>" ("no such file or folder", "unknown file
// type '.ply' ...", or the format's own causes).
//
// Meshes: a glTF file's mesh is `mesh` when given (a mesh's or its node's
// name; Blender's "Face.001" also matches "Face" and the other way round,
// when that is unique), else its only mesh, else its only mesh with morph
// targets (said in SceneContext::note); otherwise InputError listing the
// meshes ("<path>: has 3 meshes (Eyes, Face, Teeth): choose one ..."). The
// node's transform is applied: positions are in scene coordinates.
std::unique_ptr<ShapeSource> open_shape_source(const std::string& path, const std::string& mesh = "");

// Dispatches on the path as open_shape_source does and reads every shape.
BlendshapeSet read_blendshape_set(const std::string& path, const std::string& mesh = "");

}  // namespace keysmith
