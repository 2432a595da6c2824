// Where a glTF file's mesh sits in its file, kept so that an output can put
// the result back as it was: the node and mesh names, their extras and the
// node's transform. Readers apply the transform (keysmith works in scene
// coordinates, so a source and a target whose nodes scale or move them
// differently still line up); the GLB writer writes the transform back and
// stores the positions in the mesh's own coordinates, so the object comes
// back where, and as large as, it was.
#pragma once

#include <Eigen/Core>
#include <string>

namespace keysmith {

struct SceneContext {
  std::string mesh_name, node_name;  // "" when the file gives none
  std::string mesh_extras;           // mesh.extras without targetNames, a JSON object as text; "" for none
  std::string asset_extras;          // asset.extras, a JSON object as text; "" for none
  // The node's transform as written back: its own members ("matrix", or
  // "translation" / "rotation" / "scale") when no parent moves it, else the
  // whole "matrix"; "" for none.
  std::string transform_json;
  // Mesh coordinates to scene coordinates (what readers applied); a writer
  // given scene positions stores world^-1 of them.
  Eigen::Matrix4d world = Eigen::Matrix4d::Identity();
  // How the mesh was chosen among several ("" when the file has one).
  std::string note;
};

}  // namespace keysmith
