// Format dispatch and the validation shared by all blendshape readers.
#include <algorithm>
#include <cctype>
#include <filesystem>
#include <string>
#include <unordered_map>

#include "host/core/errors.h"
#include "host/io/blendshape_io.h"

namespace keysmith {

namespace {

std::string in_quotes(const std::string& s) { return "'" + s + "'"; }

std::string shape_label(const BlendshapeSet& set, size_t k) {
  return "shape " + std::to_string(k) + " " + in_quotes(set.names[k]);
}

// Index of the first row of V holding a NaN or infinity, or -1.
Eigen::Index first_non_finite_row(const Eigen::MatrixXd& V) {
  for (Eigen::Index i = 0; i < V.rows(); ++i)
    if (!V.row(i).allFinite()) return i;
  return -1;
}

}  // namespace

void validate_blendshape_set(const BlendshapeSet& set, const std::string& path) {
  const auto fail = [&](const std::string& cause) { throw InputError(path + ": " + cause); };
  const Mesh& mesh = set.neutral;
  if (mesh.V.cols() != 3) fail("vertex positions have " + std::to_string(mesh.V.cols()) + " columns, expected 3");
  if (mesh.F.cols() != 3) fail("triangles have " + std::to_string(mesh.F.cols()) + " columns, expected 3");
  if (mesh.F.rows() == 0) fail("the mesh has no triangles");
  if (set.names.size() != set.shapes.size())
    fail(std::to_string(set.names.size()) + " names for " + std::to_string(set.shapes.size()) + " shapes");

  const Eigen::Index vertex_count = mesh.V.rows();
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    for (int c = 0; c < 3; ++c)
      if (mesh.F(f, c) < 0 || mesh.F(f, c) >= vertex_count)
        fail("triangle " + std::to_string(f) + " references vertex " + std::to_string(mesh.F(f, c)) +
             ", the mesh has " + std::to_string(vertex_count) + " vertices");
  if (const Eigen::Index i = first_non_finite_row(mesh.V); i >= 0)
    fail("neutral vertex " + std::to_string(i) + " has a non-finite coordinate");

  std::unordered_map<std::string, size_t> first_index;
  for (size_t k = 0; k < set.shapes.size(); ++k) {
    const std::string& name = set.names[k];
    if (name.empty()) fail("shape " + std::to_string(k) + " has an empty name");
    if (const auto [it, inserted] = first_index.emplace(name, k); !inserted)
      fail("duplicate target name " + in_quotes(name) + " (shapes " + std::to_string(it->second) + " and " +
           std::to_string(k) + ")");
    const Eigen::MatrixXd& S = set.shapes[k];
    if (S.rows() != vertex_count || S.cols() != 3)
      fail(shape_label(set, k) + " has " + std::to_string(S.rows()) + " vertices, neutral has " +
           std::to_string(vertex_count));
    if (const Eigen::Index i = first_non_finite_row(S); i >= 0)
      fail(shape_label(set, k) + " vertex " + std::to_string(i) + " has a non-finite coordinate");
  }
}

BlendshapeSet read_blendshape_set(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(path, ec)) return read_obj_folder(path);
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext == ".glb" || ext == ".gltf") return read_gltf(path);
  if (!fs::exists(path, ec)) throw InputError(path + ": no such file or folder");
  throw InputError(path + ": unknown file type" + (ext.empty() ? std::string() : " " + in_quotes(ext)) +
                   " (expected a .glb or .gltf file, or a folder of OBJ files)");
}

}  // namespace keysmith
