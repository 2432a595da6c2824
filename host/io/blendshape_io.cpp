// Opening a blendshape set by its path (host/io/blendshape_io.h).
#include "host/io/blendshape_io.h"

#include <algorithm>
#include <cctype>
#include <filesystem>

#include "host/core/errors.h"

namespace keysmith {

std::unique_ptr<ShapeSource> open_shape_source(const std::string& path, const std::string& mesh) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(path, ec)) return open_obj_folder_source(path);
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == ".glb" || ext == ".gltf") return open_gltf_source(path, mesh);
  if (!fs::exists(path, ec)) throw InputError(path + ": no such file or folder");
  throw InputError(path + ": unknown file type" + (ext.empty() ? std::string() : " '" + ext + "'") +
                   " (expected a .glb or .gltf file, or a folder of OBJ files)");
}

BlendshapeSet read_blendshape_set(const std::string& path, const std::string& mesh) {
  return read_all_shapes(*open_shape_source(path, mesh));
}

}  // namespace keysmith
