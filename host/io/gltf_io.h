// glTF 2.0 files: read shape by shape (a ShapeSource) or whole, and written
// whole (GlbWriter streams them: glb_writer.h).
#pragma once

#include <memory>
#include <string>

#include "host/core/mesh.h"
#include "host/io/shape_source.h"

namespace keysmith {

// A glTF 2.0 file, binary or JSON (by its first bytes, not its extension),
// opened as open_shape_source (blendshape_io.h) documents: everything but
// the shapes' data is read and checked now, each shape when asked for.
std::unique_ptr<ShapeSource> open_gltf_source(const std::string& path, const std::string& mesh = "");

// glTF 2.0 binary or JSON. Reads one mesh (`mesh`, else the only one, else
// the only one with morph targets: open_shape_source), through its node's
// transform: its primitives (mode 4) are concatenated; morph target POSITION
// deltas (dense or sparse accessors) are added to the neutral. Names come from mesh.extras.targetNames, else the
// first primitive's extras.targetNames, else "target_<k>". Every shape of
// open_gltf_source, read into memory: for sets too large to
// hold, read the source shape by shape instead.
BlendshapeSet read_gltf(const std::string& path, const std::string& mesh = "");

// Writes a GLB: the neutral and one morph target per shape, named in
// mesh.extras.targetNames. Each delta is stored as a sparse accessor where that
// is smaller than dense. Written to a temporary file beside `path` and renamed,
// so a failure never leaves a half-written file. Throws InputError when the
// set is invalid (validate_blendshape_set) or the file cannot be written. One
// GlbWriter (glb_writer.h) fed every shape.
void write_glb(const BlendshapeSet& set, const std::string& path);

}  // namespace keysmith
