// A GLB read back exactly as it is stored, for joining files that GlbWriter
// made (the shards of one job): the neutral and names as any reader sees
// them, each morph target's float32 POSITION delta as the file holds it
// (zeros where a sparse accessor lists nothing), and asset.extras. Handing
// those deltas to GlbWriter::prepare_delta gives the bytes they were written
// from.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "host/core/mesh.h"
#include "host/io/scene_context.h"

namespace keysmith {

class StoredGlb {
 public:
  // Reads and checks the file as open_shape_source does. Throws InputError
  // "<path>: <cause>"; "<path>: has N meshes or primitives ..." when it is not
  // the one-mesh, one-primitive layout GlbWriter writes.
  explicit StoredGlb(const std::string& path);
  ~StoredGlb();
  StoredGlb(const StoredGlb&) = delete;
  StoredGlb& operator=(const StoredGlb&) = delete;

  const std::string& path() const;
  const Mesh& neutral() const;
  const std::vector<std::string>& names() const;
  // asset.extras as compact JSON text; empty when the file has none.
  const std::string& asset_extras() const;
  // Its names, extras and node transform; neutral() is in scene coordinates
  // (the transform applied), delta() as stored.
  const SceneContext& scene() const;
  // Morph target k's delta, #V x 3 floats, vertex-major.
  std::vector<float> delta(int k) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace keysmith
