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

#include <Eigen/Dense>
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/core/errors.h"
#include "host/core/mesh.h"
#include "host/io/gltf_io.h"
#include "host/io/validate.h"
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

// What a mesh is called in messages: its name, else its node's, else "mesh N".
std::string mesh_label(const gltf::Document& doc, size_t m) {
  if (!doc.meshes()[m].name.empty()) return doc.meshes()[m].name;
  if (const auto node = doc.node_of(static_cast<int>(m)); node && !node->name.empty()) return node->name;
  return "mesh " + std::to_string(m);
}

// A name without Blender's ".001" suffix for copies.
std::string base_name(const std::string& name) {
  const size_t dot = name.rfind('.');
  if (dot == std::string::npos || name.size() - dot != 4) return name;
  for (size_t i = dot + 1; i < name.size(); ++i)
    if (name[i] < '0' || name[i] > '9') return name;
  return name.substr(0, dot);
}

// The mesh a source reads (open_shape_source's rules), and how it was chosen.
size_t choose_mesh(const gltf::Document& doc, const std::string& wanted, std::string& note) {
  const std::vector<gltf::Mesh>& meshes = doc.meshes();
  const std::string& path = doc.path();
  if (meshes.empty()) fail(path, "the file has no mesh");
  std::string list;
  for (size_t m = 0; m < meshes.size(); ++m) list += (m ? ", " : "") + mesh_label(doc, m);
  const auto names_of = [&](size_t m) {
    std::vector<std::string> names{meshes[m].name};
    if (const auto node = doc.node_of(static_cast<int>(m))) names.push_back(node->name);
    return names;
  };
  if (!wanted.empty()) {
    for (const bool exact : {true, false}) {
      std::vector<size_t> found;
      for (size_t m = 0; m < meshes.size(); ++m)
        for (const std::string& name : names_of(m))
          if (!name.empty() && (exact ? name == wanted : base_name(name) == base_name(wanted))) {
            found.push_back(m);
            break;
          }
      if (found.size() == 1) return found[0];
      if (found.size() > 1) fail(path, "several meshes are called '" + wanted + "' (" + list + ")");
    }
    fail(path, "has no mesh called '" + wanted + "' (its meshes: " + list + ")");
  }
  if (meshes.size() == 1) return 0;
  std::vector<size_t> morphing;
  for (size_t m = 0; m < meshes.size(); ++m)
    if (!meshes[m].primitives.empty() && !meshes[m].primitives[0].target_positions.empty()) morphing.push_back(m);
  if (morphing.size() == 1) {
    note = path + ": " + std::to_string(meshes.size()) + " meshes (" + list + "); read '" +
           mesh_label(doc, morphing[0]) + "', the only one with morph targets";
    return morphing[0];
  }
  fail(path, "has " + std::to_string(meshes.size()) + " meshes (" + list +
                 "): choose one with --source-mesh or --target-mesh NAME");
}

// Applies a node's transform to positions (#V x 3) or, without the
// translation, to deltas.
void apply(const Eigen::Matrix4d& world, Eigen::MatrixXd& V, bool translate) {
  const Eigen::Matrix3d A = world.block<3, 3>(0, 0);
  const Eigen::RowVector3d t = world.block<3, 1>(0, 3).transpose();
  V = V * A.transpose();
  if (translate) V.rowwise() += t;
}

// The node's transform is applied to the neutral and to every shape, so that
// positions are in scene coordinates (scene_context.h); a mesh no node shows
// is read as it is.
class GltfShapeSource final : public ShapeSource {
 public:
  GltfShapeSource(const std::string& path, const std::string& wanted) : doc_(path) {
    mesh_index_ = choose_mesh(doc_, wanted, scene_.note);
    const gltf::Mesh& mesh = doc_.meshes()[mesh_index_];
    if (mesh.primitives.empty())
      fail(path, (mesh.name.empty() ? "mesh " + std::to_string(mesh_index_) : "mesh '" + mesh.name + "'") +
                     " has no primitives");
    scene_.mesh_name = mesh.name;
    scene_.mesh_extras = mesh.extras;
    scene_.asset_extras = doc_.asset_extras();
    if (const auto node = doc_.node_of(static_cast<int>(mesh_index_))) {
      scene_.node_name = node->name;
      scene_.world = node->world;
      if (!node->has_parent_transform) {
        scene_.transform_json = node->transform_json;
      } else {
        nlohmann::json matrix = nlohmann::json::array();
        for (int c = 0; c < 4; ++c)
          for (int r = 0; r < 4; ++r) matrix.push_back(node->world(r, c));
        scene_.transform_json = nlohmann::json{{"matrix", matrix}}.dump();
      }
      const double det = scene_.world.block<3, 3>(0, 0).determinant();
      if (!std::isfinite(det) || std::abs(det) < 1e-30)
        fail(path, "node '" + node->name + "' has a transform that flattens the mesh (its determinant is " +
                       std::to_string(det) + ")");
    }
    transformed_ = !scene_.world.isIdentity(0.0);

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
    if (transformed_) apply(scene_.world, neutral_.V, true);
    validate_neutral(neutral_, path);
    validate_shape_names(names_, path);
    diagonal_ = bounding_box_diagonal(neutral_.V);
  }

  const std::string& path() const override { return doc_.path(); }
  const SceneContext* scene() const override { return &scene_; }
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
      Eigen::MatrixXd D(n, 3);
      for (Eigen::Index i = 0; i < n; ++i)
        for (Eigen::Index c = 0; c < 3; ++c) D(i, c) = delta[static_cast<size_t>(i * 3 + c)];
      if (transformed_) apply(scene_.world, D, false);
      S.middleRows(v0, n) = neutral_.V.middleRows(v0, n) + D;
    }
    validate_expression(S, neutral_, diagonal_, k, names_[index], path());
    return S;
  }

 private:
  gltf::Document doc_;
  size_t mesh_index_ = 0;
  SceneContext scene_;
  bool transformed_ = false;  // the node moves the mesh: positions are transformed on read
  Mesh neutral_;
  double diagonal_ = 0;  // of the neutral, for validate_expression
  std::vector<std::string> names_;
  std::vector<Eigen::Index> part_first_;  // first vertex of each primitive
  // Per shape k and primitive p, at k * #primitives + p: where its POSITION
  // delta lies, or nullopt for none.
  std::vector<std::optional<gltf::AccessorPlan>> targets_;
};

}  // namespace

std::unique_ptr<ShapeSource> open_gltf_source(const std::string& path, const std::string& mesh) {
  return std::make_unique<GltfShapeSource>(path, mesh);
}

BlendshapeSet read_gltf(const std::string& path, const std::string& mesh) {
  return read_all_shapes(GltfShapeSource(path, mesh));
}

void write_glb(const BlendshapeSet& set, const std::string& path) {
  validate_blendshape_set(set, path);
  GlbWriter writer(path, set.neutral);
  for (size_t k = 0; k < set.shapes.size(); ++k) writer.add(set.names[k], set.shapes[k]);
  writer.finish();
}

}  // namespace keysmith
