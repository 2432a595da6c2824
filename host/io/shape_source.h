// Expressions read one at a time, so that a job's memory does not grow with
// the number of expressions: the neutral and the names are read when the
// source is opened, each shape only when asked for. A capture sequence of
// ten thousand frames is read frame by frame.
//
// Memory: a glTF source holds the neutral (#V x 3 double, #F x 3 int), the
// names, and a few dozen bytes per morph target and primitive saying where
// its bytes lie in the file (buffers stay on disk, except those embedded as
// data: URIs, which are decoded once). shape(k) reads that target's bytes
// with pread and returns a fresh #V x 3 matrix; nothing is cached.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "host/core/mesh.h"
#include "host/io/scene_context.h"

namespace keysmith {

class ShapeSource {
 public:
  virtual ~ShapeSource() = default;

  // The file (or folder) the shapes come from, for messages.
  virtual const std::string& path() const = 0;
  // Validated when the source is opened (validate_neutral): #V x 3 finite
  // positions, #F x 3 triangles (at least one) with indices in range.
  virtual const Mesh& neutral() const = 0;
  // One unique, non-empty name per shape, in file order.
  virtual const std::vector<std::string>& names() const = 0;

  // Absolute positions of shape k (#V x 3, the neutral's vertex order). Safe
  // to call from several threads at once for different or equal k. Throws
  // InputError "<path>: <cause>" naming the shape when its data cannot be
  // read or is not finite ("<path>: shape 3 'smile' vertex 7 has a non-finite
  // coordinate", the message validate_blendshape_set gives); the other shapes
  // stay readable. Throws std::out_of_range for k outside 0..shape_count()-1.
  virtual Eigen::MatrixXd shape(int k) const = 0;

  int shape_count() const { return static_cast<int>(names().size()); }
  int vertex_count() const { return static_cast<int>(neutral().V.rows()); }
  int triangle_count() const { return static_cast<int>(neutral().F.rows()); }
  // Index of the shape called `name`, or -1.
  int find(const std::string& name) const;
  // A glTF source's names, extras and transform (scene_context.h); null for
  // other formats.
  virtual const SceneContext* scene() const { return nullptr; }
};

// A source over a set already in memory (tests, generated input). `set` must
// outlive the source. The neutral and names are checked now, each shape when
// it is read, with the messages of validate_blendshape_set.
std::unique_ptr<ShapeSource> memory_shape_source(const BlendshapeSet& set, const std::string& path);

// Every shape of `source`, read in order into a set and validated
// (validate_blendshape_set): what read_gltf, read_obj_folder and
// read_blendshape_set return.
BlendshapeSet read_all_shapes(const ShapeSource& source);

}  // namespace keysmith
