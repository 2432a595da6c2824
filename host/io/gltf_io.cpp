// glTF 2.0 reading (binary and JSON) as a shape source, and write_glb.
//
// The source checks the whole mesh when it is opened: primitives, modes,
// POSITION, morph-target counts, every accessor a shape will read (type,
// count, byte ranges against bufferView, buffer and file), the neutral's
// positions and triangles (read and validated), the names. A shape's data are
// read only in shape(k), and its finiteness checked there, so that a bad
// morph target fails alone. read_gltf is every shape of the source, so there
// is one way a glTF file is read and checked.
#include <tiny_gltf.h>

#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/core/errors.h"
#include "host/core/mesh.h"
#include "host/io/blendshape_io.h"
#include "host/io/glb_writer.h"
#include "host/io/gltf_document.h"
#include "host/io/shape_source.h"

namespace keysmith {

namespace {

[[noreturn]] void fail(const std::string& path, const std::string& cause) { throw InputError(path + ": " + cause); }

// The plan of a float32 VEC3 accessor (a POSITION or its morph-target delta).
gltf::AccessorPlan position_plan(const gltf::Document& doc, int index, const std::string& what) {
  if (index < 0 || static_cast<size_t>(index) >= doc.accessors().size())
    fail(doc.path(), what + " refers to missing accessor " + std::to_string(index));
  const gltf::Accessor& a = doc.accessors()[static_cast<size_t>(index)];
  if (a.component_type != TINYGLTF_COMPONENT_TYPE_FLOAT || a.type != TINYGLTF_TYPE_VEC3)
    fail(doc.path(), what + " is not float32 VEC3");
  return doc.plan(index);
}

bool is_index_type(int component_type) {
  return component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
         component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT ||
         component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
}

// Triangle vertex indices of one primitive, relative to that primitive.
std::vector<int> read_triangle_indices(const gltf::Document& doc, const gltf::Primitive& prim, size_t vertex_count,
                                       const std::string& what) {
  std::vector<int> indices;
  if (prim.indices < 0) {
    // Non-indexed geometry: vertices 0, 1, 2, ... in order.
    indices.resize(vertex_count);
    for (size_t i = 0; i < vertex_count; ++i) indices[i] = static_cast<int>(i);
  } else {
    if (static_cast<size_t>(prim.indices) >= doc.accessors().size())
      fail(doc.path(), what + " refers to missing indices accessor " + std::to_string(prim.indices));
    const gltf::Accessor& a = doc.accessors()[static_cast<size_t>(prim.indices)];
    if (a.type != TINYGLTF_TYPE_SCALAR || !is_index_type(a.component_type))
      fail(doc.path(), what + " indices are not uint8/uint16/uint32 SCALAR");
    const std::vector<double> values = doc.read_accessor(prim.indices);
    indices.resize(values.size());
    for (size_t i = 0; i < values.size(); ++i) {
      if (values[i] >= static_cast<double>(vertex_count))
        fail(doc.path(), what + " index " + std::to_string(i) + " references vertex " +
                             std::to_string(static_cast<std::uint64_t>(values[i])) + ", the primitive has " +
                             std::to_string(vertex_count) + " vertices");
      indices[i] = static_cast<int>(values[i]);
    }
  }
  if (indices.size() % 3 != 0)
    fail(doc.path(), what + " has " + std::to_string(indices.size()) + " indices, not a multiple of 3");
  return indices;
}

// Node transforms are deliberately not applied: the tool works in the mesh's
// own coordinates, which is also what write_glb stores (one node, identity).
class GltfShapeSource final : public ShapeSource {
 public:
  explicit GltfShapeSource(const std::string& path) : doc_(path) {
    if (!doc_.mesh()) fail(path, "the file has no mesh");
    const gltf::Mesh& mesh = *doc_.mesh();
    if (mesh.primitives.empty()) fail(path, "mesh 0 has no primitives");

    const size_t target_count = mesh.primitives[0].target_positions.size();
    if (mesh.target_names)
      names_ = *mesh.target_names;
    else
      for (size_t k = 0; k < target_count; ++k) names_.push_back("target_" + std::to_string(k));
    if (names_.size() != target_count)
      fail(path, "targetNames has " + std::to_string(names_.size()) + " names for " + std::to_string(target_count) +
                     " morph targets");

    // Primitive by primitive, in file order, the checks read_gltf always
    // made; the neutral is read, the targets only planned.
    std::vector<Eigen::MatrixXd> part_V;
    std::vector<std::vector<int>> part_indices;
    const bool several = mesh.primitives.size() > 1;
    targets_.resize(target_count * mesh.primitives.size());
    for (size_t p = 0; p < mesh.primitives.size(); ++p) {
      const gltf::Primitive& prim = mesh.primitives[p];
      const std::string what = "primitive " + std::to_string(p);
      if (prim.mode != TINYGLTF_MODE_TRIANGLES)
        fail(path, what + " has mode " + std::to_string(prim.mode) + ", only triangles (mode 4) are supported");
      const auto position = prim.attributes.find("POSITION");
      if (position == prim.attributes.end()) fail(path, what + " has no POSITION attribute");
      if (prim.target_positions.size() != target_count)
        fail(path, what + " has " + std::to_string(prim.target_positions.size()) + " morph targets, primitive 0 has " +
                       std::to_string(target_count));

      const gltf::AccessorPlan neutral = position_plan(doc_, position->second, what + " POSITION");
      const std::vector<double> xyz = doc_.read(neutral);
      Eigen::MatrixXd V(static_cast<Eigen::Index>(neutral.count), 3);
      for (Eigen::Index i = 0; i < V.rows(); ++i)
        for (Eigen::Index c = 0; c < 3; ++c) V(i, c) = xyz[static_cast<size_t>(i * 3 + c)];
      part_indices.push_back(read_triangle_indices(doc_, prim, static_cast<size_t>(V.rows()), what));

      for (size_t k = 0; k < target_count; ++k) {
        // A target that morphs only normals or tangents leaves positions alone.
        if (prim.target_positions[k] < 0) continue;
        const std::string target = "morph target " + std::to_string(k) + " '" + names_[k] + "'";
        gltf::AccessorPlan plan = position_plan(doc_, prim.target_positions[k], target + " POSITION");
        if (plan.count != static_cast<std::uint64_t>(V.rows()))
          fail(path, target + " has " + std::to_string(plan.count) + " vertices, neutral has " +
                         std::to_string(V.rows()) + (several ? " in " + what : ""));
        targets_[k * mesh.primitives.size() + p] = std::move(plan);
      }
      part_V.push_back(std::move(V));
    }

    // Several primitives are one mesh: vertices concatenated, indices offset.
    Eigen::Index vertex_total = 0, triangle_total = 0;
    for (size_t p = 0; p < part_V.size(); ++p) {
      part_first_.push_back(vertex_total);
      vertex_total += part_V[p].rows();
      triangle_total += static_cast<Eigen::Index>(part_indices[p].size() / 3);
    }
    neutral_.V.resize(vertex_total, 3);
    neutral_.F.resize(triangle_total, 3);
    Eigen::Index f0 = 0;
    for (size_t p = 0; p < part_V.size(); ++p) {
      const Eigen::Index v0 = part_first_[p];
      neutral_.V.middleRows(v0, part_V[p].rows()) = part_V[p];
      const std::vector<int>& indices = part_indices[p];
      for (size_t t = 0; t < indices.size() / 3; ++t)
        for (size_t c = 0; c < 3; ++c)
          neutral_.F(f0 + static_cast<Eigen::Index>(t), static_cast<Eigen::Index>(c)) =
              indices[3 * t + c] + static_cast<int>(v0);
      f0 += static_cast<Eigen::Index>(indices.size() / 3);
    }
    validate_neutral(neutral_, path);
    validate_shape_names(names_, path);
    diagonal_ = bounding_box_diagonal(neutral_.V);
  }

  const std::string& path() const override { return doc_.path(); }
  const Mesh& neutral() const override { return neutral_; }
  const std::vector<std::string>& names() const override { return names_; }

  Eigen::MatrixXd shape(int k) const override {
    if (k < 0 || k >= shape_count())
      throw std::out_of_range(path() + ": shape " + std::to_string(k) + " of " + std::to_string(shape_count()));
    const auto index = static_cast<size_t>(k);
    const size_t primitive_count = part_first_.size();
    const std::string context = "morph target " + std::to_string(k) + " '" + names_[index] + "'";
    Eigen::MatrixXd S(neutral_.V.rows(), 3);
    for (size_t p = 0; p < primitive_count; ++p) {
      const Eigen::Index v0 = part_first_[p];
      const Eigen::Index n = (p + 1 < primitive_count ? part_first_[p + 1] : neutral_.V.rows()) - v0;
      const std::optional<gltf::AccessorPlan>& plan = targets_[index * primitive_count + p];
      // Neutral plus delta in double, as read_gltf always computed it (a
      // missing delta adds zeros, which turns -0 into +0 as it always did).
      if (!plan) {
        S.middleRows(v0, n) = neutral_.V.middleRows(v0, n) + Eigen::MatrixXd::Zero(n, 3);
        continue;
      }
      const std::vector<double> delta = doc_.read(*plan, context);
      for (Eigen::Index i = 0; i < n; ++i)
        for (Eigen::Index c = 0; c < 3; ++c)
          S(v0 + i, c) = neutral_.V(v0 + i, c) + delta[static_cast<size_t>(i * 3 + c)];
    }
    validate_expression(S, neutral_, diagonal_, k, names_[index], path());
    return S;
  }

 private:
  gltf::Document doc_;
  Mesh neutral_;
  double diagonal_ = 0;  // of the neutral, for validate_expression
  std::vector<std::string> names_;
  std::vector<Eigen::Index> part_first_;  // first vertex of each primitive
  // Per shape k and primitive p, at k * #primitives + p: where its POSITION
  // delta lies, or nullopt for none.
  std::vector<std::optional<gltf::AccessorPlan>> targets_;
};

}  // namespace

std::unique_ptr<ShapeSource> open_gltf_source(const std::string& path) {
  return std::make_unique<GltfShapeSource>(path);
}

BlendshapeSet read_gltf(const std::string& path) { return read_all_shapes(GltfShapeSource(path)); }

void write_glb(const BlendshapeSet& set, const std::string& path) {
  validate_blendshape_set(set, path);
  GlbWriter writer(path, set.neutral);
  for (size_t k = 0; k < set.shapes.size(); ++k) writer.add(set.names[k], set.shapes[k]);
  writer.finish();
}

}  // namespace keysmith
