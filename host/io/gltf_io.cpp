// glTF 2.0 reading (binary and JSON) and GLB writing, through tinygltf.
//
// tinygltf parses accessors but leaves decoding to the caller; in particular it
// does not expand sparse accessors (the ICT identity files use them for every
// morph target), so accessor decoding is done here.
#include <tiny_gltf.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iterator>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "host/core/atomic_file.h"
#include "host/core/errors.h"
#include "host/io/blendshape_io.h"
#include "host/io/gltf_labels.h"

namespace keysmith {

namespace {

[[noreturn]] void fail(const std::string& path, const std::string& cause) { throw InputError(path + ": " + cause); }

// tinygltf's messages may span several lines; errors here are one line.
std::string one_line(const std::string& text) {
  std::string out;
  bool pending_separator = false;
  for (const char c : text) {
    if (c == '\n' || c == '\r') {
      pending_separator = !out.empty();
      continue;
    }
    if (pending_separator) out += "; ";
    pending_separator = false;
    out += c;
  }
  return out.empty() ? "unknown error" : out;
}

// ---------------------------------------------------------------- reading

// Start of `count` elements of `element_size` bytes, `stride` bytes apart, at
// `offset` into bufferView `view`, after checking they lie inside the view and
// the view inside its buffer, so a malformed file cannot read out of bounds.
const unsigned char* view_elements(const tinygltf::Model& model, int view, size_t offset, size_t element_size,
                                   size_t stride, size_t count, const std::string& path, const std::string& what) {
  if (view < 0 || static_cast<size_t>(view) >= model.bufferViews.size())
    fail(path, what + " refers to missing bufferView " + std::to_string(view));
  const tinygltf::BufferView& bv = model.bufferViews[static_cast<size_t>(view)];
  if (bv.buffer < 0 || static_cast<size_t>(bv.buffer) >= model.buffers.size())
    fail(path, "bufferView " + std::to_string(view) + " refers to missing buffer " + std::to_string(bv.buffer));
  const std::vector<unsigned char>& data = model.buffers[static_cast<size_t>(bv.buffer)].data;
  if (bv.byteOffset > data.size() || bv.byteLength > data.size() - bv.byteOffset)
    fail(path, "bufferView " + std::to_string(view) + " extends past the end of its buffer");
  // Written with divisions so that absurd counts or strides cannot overflow.
  if (count > 0 && (offset > bv.byteLength || bv.byteLength - offset < element_size ||
                    (count - 1) > (bv.byteLength - offset - element_size) / stride))
    fail(path, what + " reads past the end of bufferView " + std::to_string(view));
  return data.data() + bv.byteOffset + offset;
}

double component_value(const unsigned char* p, int component_type) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_FLOAT: {
      float v;
      std::memcpy(&v, p, sizeof v);
      return v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
      std::uint32_t v;
      std::memcpy(&v, p, sizeof v);
      return v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      std::uint16_t v;
      std::memcpy(&v, p, sizeof v);
      return v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return *p;
    // Positions are float and indices unsigned; callers reject the other types.
    default: return std::numeric_limits<double>::quiet_NaN();
  }
}

// Decodes `count` elements of `components` values each into out[0 .. count*components).
void decode_elements(const tinygltf::Model& model, int view, size_t offset, int component_type, int components,
                     size_t count, bool honour_stride, const std::string& path, const std::string& what,
                     std::vector<double>& out) {
  const int component_size = tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(component_type));
  if (component_size <= 0 || component_type == TINYGLTF_COMPONENT_TYPE_DOUBLE)
    fail(path, what + " has unsupported componentType " + std::to_string(component_type));
  const size_t element_size = static_cast<size_t>(component_size) * static_cast<size_t>(components);
  const tinygltf::BufferView* bv = (view >= 0 && static_cast<size_t>(view) < model.bufferViews.size())
                                       ? &model.bufferViews[static_cast<size_t>(view)]
                                       : nullptr;
  // Sparse index and value views are tightly packed by definition; only
  // vertex-attribute views may be interleaved.
  const size_t stride = (honour_stride && bv && bv->byteStride != 0) ? bv->byteStride : element_size;
  if (stride < element_size) fail(path, what + " has byteStride " + std::to_string(stride) + " below its element size");
  const unsigned char* base = view_elements(model, view, offset, element_size, stride, count, path, what);
  out.resize(count * static_cast<size_t>(components));
  for (size_t i = 0; i < count; ++i)
    for (int c = 0; c < components; ++c)
      out[i * static_cast<size_t>(components) + static_cast<size_t>(c)] =
          component_value(base + i * stride + static_cast<size_t>(c * component_size), component_type);
}

bool is_index_type(int component_type) {
  return component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
         component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT ||
         component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
}

// All values of accessor `index`, element by element: the bufferView data, or
// zeros without one, then overwritten by the sparse entries if any.
std::vector<double> read_accessor(const tinygltf::Model& model, int index, const std::string& path) {
  if (index < 0 || static_cast<size_t>(index) >= model.accessors.size())
    fail(path, "missing accessor " + std::to_string(index));
  const tinygltf::Accessor& a = model.accessors[static_cast<size_t>(index)];
  const std::string what = "accessor " + std::to_string(index);
  const int components = tinygltf::GetNumComponentsInType(static_cast<std::uint32_t>(a.type));
  if (components <= 0) fail(path, what + " has unsupported type " + std::to_string(a.type));

  // Vertex and index counts end up in int; a larger count is a corrupt file.
  if (a.count > static_cast<size_t>(std::numeric_limits<int>::max()) / static_cast<size_t>(components))
    fail(path, what + " has an implausible count " + std::to_string(a.count));

  std::vector<double> values(a.count * static_cast<size_t>(components), 0.0);
  if (a.bufferView >= 0)
    decode_elements(model, a.bufferView, a.byteOffset, a.componentType, components, a.count, true, path, what, values);

  if (a.sparse.isSparse) {
    if (a.sparse.count < 0) fail(path, what + " has a negative sparse count");
    const size_t n = static_cast<size_t>(a.sparse.count);
    if (!is_index_type(a.sparse.indices.componentType))
      fail(path,
           what + " has sparse indices of unsupported componentType " + std::to_string(a.sparse.indices.componentType));
    if (a.sparse.indices.byteOffset < 0 || a.sparse.values.byteOffset < 0)
      fail(path, what + " has a negative sparse byteOffset");
    std::vector<double> sparse_indices, sparse_values;
    decode_elements(model, a.sparse.indices.bufferView, static_cast<size_t>(a.sparse.indices.byteOffset),
                    a.sparse.indices.componentType, 1, n, false, path, what + " sparse indices", sparse_indices);
    decode_elements(model, a.sparse.values.bufferView, static_cast<size_t>(a.sparse.values.byteOffset), a.componentType,
                    components, n, false, path, what + " sparse values", sparse_values);
    for (size_t j = 0; j < n; ++j) {
      const auto element = static_cast<size_t>(sparse_indices[j]);
      if (element >= a.count)
        fail(path, what + " sparse index " + std::to_string(element) + " is out of range (count " +
                       std::to_string(a.count) + ")");
      for (size_t c = 0; c < static_cast<size_t>(components); ++c)
        values[element * static_cast<size_t>(components) + c] = sparse_values[j * static_cast<size_t>(components) + c];
    }
  }
  return values;
}

Eigen::MatrixXd read_positions(const tinygltf::Model& model, int index, const std::string& path,
                               const std::string& what) {
  if (index < 0 || static_cast<size_t>(index) >= model.accessors.size())
    fail(path, what + " refers to missing accessor " + std::to_string(index));
  const tinygltf::Accessor& a = model.accessors[static_cast<size_t>(index)];
  if (a.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT || a.type != TINYGLTF_TYPE_VEC3)
    fail(path, what + " is not float32 VEC3");
  const std::vector<double> values = read_accessor(model, index, path);
  Eigen::MatrixXd V(static_cast<Eigen::Index>(a.count), 3);
  for (Eigen::Index i = 0; i < V.rows(); ++i)
    for (Eigen::Index c = 0; c < 3; ++c) V(i, c) = values[static_cast<size_t>(i * 3 + c)];
  return V;
}

// Triangle vertex indices of one primitive, relative to that primitive.
std::vector<int> read_triangle_indices(const tinygltf::Model& model, const tinygltf::Primitive& prim,
                                       size_t vertex_count, const std::string& path, const std::string& what) {
  std::vector<int> indices;
  if (prim.indices < 0) {
    // Non-indexed geometry: vertices 0, 1, 2, ... in order.
    indices.resize(vertex_count);
    for (size_t i = 0; i < vertex_count; ++i) indices[i] = static_cast<int>(i);
  } else {
    if (static_cast<size_t>(prim.indices) >= model.accessors.size())
      fail(path, what + " refers to missing indices accessor " + std::to_string(prim.indices));
    const tinygltf::Accessor& a = model.accessors[static_cast<size_t>(prim.indices)];
    if (a.type != TINYGLTF_TYPE_SCALAR || !is_index_type(a.componentType))
      fail(path, what + " indices are not uint8/uint16/uint32 SCALAR");
    const std::vector<double> values = read_accessor(model, prim.indices, path);
    indices.resize(values.size());
    for (size_t i = 0; i < values.size(); ++i) {
      if (values[i] >= static_cast<double>(vertex_count))
        fail(path, what + " index " + std::to_string(i) + " references vertex " +
                       std::to_string(static_cast<std::uint64_t>(values[i])) + ", the primitive has " +
                       std::to_string(vertex_count) + " vertices");
      indices[i] = static_cast<int>(values[i]);
    }
  }
  if (indices.size() % 3 != 0)
    fail(path, what + " has " + std::to_string(indices.size()) + " indices, not a multiple of 3");
  return indices;
}

// extras.targetNames of a mesh or primitive, if present.
std::optional<std::vector<std::string>> target_names(const tinygltf::Value& extras, const std::string& path,
                                                     const std::string& what) {
  if (!extras.IsObject() || !extras.Has("targetNames")) return std::nullopt;
  const tinygltf::Value& list = extras.Get("targetNames");
  if (!list.IsArray()) fail(path, what + ".extras.targetNames is not an array");
  std::vector<std::string> names;
  for (size_t k = 0; k < list.ArrayLen(); ++k) {
    const tinygltf::Value& name = list.Get(static_cast<int>(k));
    if (!name.IsString()) fail(path, what + ".extras.targetNames[" + std::to_string(k) + "] is not a string");
    names.push_back(name.Get<std::string>());
  }
  return names;
}

tinygltf::Model load_model(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, std::string("cannot open file: ") + std::strerror(errno));
  const std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) fail(path, "cannot read file");
  if (bytes.size() > std::numeric_limits<unsigned int>::max()) fail(path, "file too large for tinygltf");

  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string err, warn;
  // External buffers of a .gltf are resolved relative to the file's folder.
  const std::string base_dir = std::filesystem::path(path).parent_path().string();
  const auto length = static_cast<unsigned int>(bytes.size());
  const bool binary = bytes.size() >= 4 && std::memcmp(bytes.data(), "glTF", 4) == 0;
  const bool ok = binary ? loader.LoadBinaryFromMemory(&model, &err, &warn, bytes.data(), length, base_dir)
                         : loader.LoadASCIIFromString(&model, &err, &warn, reinterpret_cast<const char*>(bytes.data()),
                                                      length, base_dir);
  if (!ok) fail(path, (binary ? "invalid GLB: " : "invalid glTF: ") + one_line(err));
  return model;
}

// ---------------------------------------------------------------- writing

class GlbBuilder {
 public:
  GlbBuilder() { model_.buffers.emplace_back(); }

  // Appends `bytes` as a new bufferView, 4-byte aligned as glTF requires for
  // float and uint32 data. `target` 0 leaves the target unset (sparse data).
  int add_view(const void* bytes, size_t size, int target) {
    std::vector<unsigned char>& data = model_.buffers[0].data;
    data.resize((data.size() + 3) / 4 * 4, 0);
    tinygltf::BufferView bv;
    bv.buffer = 0;
    bv.byteOffset = data.size();
    bv.byteLength = size;
    bv.target = target;
    const auto* p = static_cast<const unsigned char*>(bytes);
    data.insert(data.end(), p, p + size);
    model_.bufferViews.push_back(bv);
    return static_cast<int>(model_.bufferViews.size() - 1);
  }

  int add_accessor(tinygltf::Accessor accessor) {
    model_.accessors.push_back(std::move(accessor));
    return static_cast<int>(model_.accessors.size() - 1);
  }

  tinygltf::Model& model() { return model_; }

 private:
  tinygltf::Model model_;
};

// Float32 VEC3 accessor header with the exact float32 min/max the validator checks.
tinygltf::Accessor vec3_accessor(const std::vector<float>& xyz, bool include_zero) {
  tinygltf::Accessor a;
  a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  a.type = TINYGLTF_TYPE_VEC3;
  a.count = xyz.size() / 3;
  std::vector<float> lo(3, include_zero ? 0.0f : std::numeric_limits<float>::infinity());
  std::vector<float> hi(3, include_zero ? 0.0f : -std::numeric_limits<float>::infinity());
  for (size_t i = 0; i < xyz.size(); ++i) {
    lo[i % 3] = std::min(lo[i % 3], xyz[i]);
    hi[i % 3] = std::max(hi[i % 3], xyz[i]);
  }
  a.minValues.assign(lo.begin(), lo.end());
  a.maxValues.assign(hi.begin(), hi.end());
  return a;
}

size_t aligned4(size_t n) { return (n + 3) / 4 * 4; }

// Adds one morph-target POSITION delta, dense or sparse, whichever is smaller.
int add_delta(GlbBuilder& glb, const std::vector<float>& delta) {
  const size_t vertex_count = delta.size() / 3;
  std::vector<std::uint32_t> nonzero;
  for (size_t i = 0; i < vertex_count; ++i)
    if (delta[3 * i] != 0.0f || delta[3 * i + 1] != 0.0f || delta[3 * i + 2] != 0.0f)
      nonzero.push_back(static_cast<std::uint32_t>(i));
  // glTF requires sparse.count >= 1, so an all-zero delta stores vertex 0's
  // zero explicitly.
  if (nonzero.empty()) nonzero.push_back(0);

  const bool short_indices = vertex_count < 65536;
  const size_t index_size = short_indices ? 2 : 4;
  const size_t sparse_bytes = aligned4(nonzero.size() * index_size) + nonzero.size() * 12;
  const size_t dense_bytes = vertex_count * 12;
  if (dense_bytes <= sparse_bytes) {
    tinygltf::Accessor a = vec3_accessor(delta, false);
    a.bufferView = glb.add_view(delta.data(), delta.size() * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER);
    return glb.add_accessor(std::move(a));
  }

  std::vector<float> values;
  values.reserve(nonzero.size() * 3);
  for (const std::uint32_t i : nonzero) values.insert(values.end(), &delta[3 * i], &delta[3 * i] + 3);
  // min/max cover all #V elements, so the implicit zeros count whenever some
  // vertices are left out.
  tinygltf::Accessor a = vec3_accessor(values, nonzero.size() < vertex_count);
  a.count = vertex_count;
  a.sparse.isSparse = true;
  a.sparse.count = static_cast<int>(nonzero.size());
  if (short_indices) {
    const std::vector<std::uint16_t> idx(nonzero.begin(), nonzero.end());
    a.sparse.indices.bufferView = glb.add_view(idx.data(), idx.size() * 2, 0);
    a.sparse.indices.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
  } else {
    a.sparse.indices.bufferView = glb.add_view(nonzero.data(), nonzero.size() * 4, 0);
    a.sparse.indices.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
  }
  a.sparse.indices.byteOffset = 0;
  a.sparse.values.bufferView = glb.add_view(values.data(), values.size() * sizeof(float), 0);
  a.sparse.values.byteOffset = 0;
  return glb.add_accessor(std::move(a));
}

// Float32 copy of V (or of V - base), refusing values float32 cannot hold.
std::vector<float> to_float32(const Eigen::MatrixXd& V, const Eigen::MatrixXd* base, const std::string& path,
                              const std::string& what) {
  std::vector<float> out(static_cast<size_t>(V.rows()) * 3);
  for (Eigen::Index i = 0; i < V.rows(); ++i)
    for (Eigen::Index c = 0; c < 3; ++c) {
      const double v = base ? V(i, c) - (*base)(i, c) : V(i, c);
      const auto f = static_cast<float>(v);
      if (!std::isfinite(f))
        fail(path, "cannot write: " + what + " vertex " + std::to_string(i) + " does not fit in float32");
      out[static_cast<size_t>(i * 3 + c)] = f;
    }
  return out;
}

tinygltf::Model build_model(const BlendshapeSet& set, const std::string& path) {
  GlbBuilder glb;
  const Mesh& neutral = set.neutral;

  const std::vector<float> positions = to_float32(neutral.V, nullptr, path, "neutral");
  tinygltf::Accessor pos = vec3_accessor(positions, false);
  pos.bufferView = glb.add_view(positions.data(), positions.size() * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER);
  const int position_accessor = glb.add_accessor(std::move(pos));

  std::vector<std::uint32_t> indices(static_cast<size_t>(neutral.F.rows()) * 3);
  for (Eigen::Index f = 0; f < neutral.F.rows(); ++f)
    for (Eigen::Index c = 0; c < 3; ++c)
      indices[static_cast<size_t>(f * 3 + c)] = static_cast<std::uint32_t>(neutral.F(f, c));
  tinygltf::Accessor idx;
  idx.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
  idx.type = TINYGLTF_TYPE_SCALAR;
  idx.count = indices.size();
  idx.bufferView = glb.add_view(indices.data(), indices.size() * 4, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
  const int index_accessor = glb.add_accessor(std::move(idx));

  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  prim.attributes["POSITION"] = position_accessor;
  prim.indices = index_accessor;
  tinygltf::Value::Array names;
  for (size_t k = 0; k < set.shapes.size(); ++k) {
    const std::vector<float> delta =
        to_float32(set.shapes[k], &neutral.V, path, "shape " + std::to_string(k) + " '" + set.names[k] + "'");
    prim.targets.push_back({{"POSITION", add_delta(glb, delta)}});
    names.emplace_back(set.names[k]);
  }

  tinygltf::Model& model = glb.model();
  tinygltf::Mesh mesh;
  mesh.primitives.push_back(std::move(prim));
  mesh.weights.assign(set.shapes.size(), 0.0);
  mesh.extras = tinygltf::Value(tinygltf::Value::Object{{"targetNames", tinygltf::Value(std::move(names))}});
  model.meshes.push_back(std::move(mesh));
  tinygltf::Node node;
  node.mesh = 0;
  model.nodes.push_back(std::move(node));
  tinygltf::Scene scene;
  scene.nodes.push_back(0);
  model.scenes.push_back(std::move(scene));
  model.defaultScene = 0;
  model.asset.version = "2.0";
  model.asset.generator = "keysmith";
  return model;
}

}  // namespace

// Node transforms are deliberately not applied: the tool works in the mesh's
// own coordinates, which is also what write_glb stores (one node, identity).
BlendshapeSet read_gltf(const std::string& path) {
  const tinygltf::Model model = load_model(path);
  if (model.meshes.empty()) fail(path, "the file has no mesh");
  const tinygltf::Mesh& mesh = model.meshes[0];
  if (mesh.primitives.empty()) fail(path, "mesh 0 has no primitives");

  const size_t target_count = mesh.primitives[0].targets.size();
  std::vector<std::string> names;
  if (auto from_mesh = target_names(mesh.extras, path, "mesh"))
    names = std::move(*from_mesh);
  else if (auto from_primitive = target_names(mesh.primitives[0].extras, path, "primitive 0"))
    names = std::move(*from_primitive);
  else
    for (size_t k = 0; k < target_count; ++k) names.push_back("target_" + std::to_string(k));
  if (names.size() != target_count)
    fail(path, "targetNames has " + std::to_string(names.size()) + " names for " + std::to_string(target_count) +
                   " morph targets");

  // Decode every primitive first, so the totals are known before assembly.
  struct Part {
    Eigen::MatrixXd V;
    std::vector<int> indices;
    std::vector<Eigen::MatrixXd> deltas;
  };
  std::vector<Part> parts;
  Eigen::Index vertex_total = 0, triangle_total = 0;
  const bool several = mesh.primitives.size() > 1;
  for (size_t p = 0; p < mesh.primitives.size(); ++p) {
    const tinygltf::Primitive& prim = mesh.primitives[p];
    const std::string what = "primitive " + std::to_string(p);
    if (prim.mode != TINYGLTF_MODE_TRIANGLES)
      fail(path, what + " has mode " + std::to_string(prim.mode) + ", only triangles (mode 4) are supported");
    const auto position = prim.attributes.find("POSITION");
    if (position == prim.attributes.end()) fail(path, what + " has no POSITION attribute");
    if (prim.targets.size() != target_count)
      fail(path, what + " has " + std::to_string(prim.targets.size()) + " morph targets, primitive 0 has " +
                     std::to_string(target_count));

    Part part;
    part.V = read_positions(model, position->second, path, what + " POSITION");
    const auto n = static_cast<size_t>(part.V.rows());
    part.indices = read_triangle_indices(model, prim, n, path, what);
    for (size_t k = 0; k < target_count; ++k) {
      const auto delta = prim.targets[k].find("POSITION");
      if (delta == prim.targets[k].end()) {
        // A target that morphs only normals or tangents leaves positions alone.
        part.deltas.push_back(Eigen::MatrixXd::Zero(part.V.rows(), 3));
        continue;
      }
      const std::string target = "morph target " + std::to_string(k) + " '" + names[k] + "'";
      part.deltas.push_back(read_positions(model, delta->second, path, target + " POSITION"));
      if (part.deltas.back().rows() != part.V.rows())
        fail(path, target + " has " + std::to_string(part.deltas.back().rows()) + " vertices, neutral has " +
                       std::to_string(part.V.rows()) + (several ? " in " + what : ""));
    }
    vertex_total += part.V.rows();
    triangle_total += static_cast<Eigen::Index>(part.indices.size() / 3);
    parts.push_back(std::move(part));
  }

  BlendshapeSet set;
  set.names = std::move(names);
  set.neutral.V.resize(vertex_total, 3);
  set.neutral.F.resize(triangle_total, 3);
  set.shapes.assign(target_count, Eigen::MatrixXd(vertex_total, 3));
  Eigen::Index v0 = 0, f0 = 0;
  for (const Part& part : parts) {
    const Eigen::Index n = part.V.rows();
    set.neutral.V.middleRows(v0, n) = part.V;
    for (size_t t = 0; t < part.indices.size() / 3; ++t)
      for (size_t c = 0; c < 3; ++c)
        set.neutral.F(f0 + static_cast<Eigen::Index>(t), static_cast<Eigen::Index>(c)) =
            part.indices[3 * t + c] + static_cast<int>(v0);
    for (size_t k = 0; k < target_count; ++k) set.shapes[k].middleRows(v0, n) = part.V + part.deltas[k];
    v0 += n;
    f0 += static_cast<Eigen::Index>(part.indices.size() / 3);
  }
  validate_blendshape_set(set, path);
  return set;
}

std::optional<Eigen::VectorXi> read_gltf_vertex_labels(const std::string& path, const std::string& attribute) {
  const tinygltf::Model model = load_model(path);
  if (model.meshes.empty()) fail(path, "the file has no mesh");
  const tinygltf::Mesh& mesh = model.meshes[0];
  const auto has_attribute = [&](const tinygltf::Primitive& prim) { return prim.attributes.count(attribute) > 0; };
  if (std::none_of(mesh.primitives.begin(), mesh.primitives.end(), has_attribute)) return std::nullopt;

  // Concatenated in primitive order, so label i belongs to vertex i of read_gltf.
  std::vector<int> labels;
  const bool several = mesh.primitives.size() > 1;
  for (size_t p = 0; p < mesh.primitives.size(); ++p) {
    const tinygltf::Primitive& prim = mesh.primitives[p];
    const std::string what = several ? "primitive " + std::to_string(p) + " " + attribute : attribute;
    const auto found = prim.attributes.find(attribute);
    if (found == prim.attributes.end())
      fail(path, "primitive " + std::to_string(p) + " has no " + attribute + " attribute, other primitives do");
    const int index = found->second;
    if (index < 0 || static_cast<size_t>(index) >= model.accessors.size())
      fail(path, what + " refers to missing accessor " + std::to_string(index));
    const tinygltf::Accessor& a = model.accessors[static_cast<size_t>(index)];
    if (a.type != TINYGLTF_TYPE_SCALAR ||
        !(is_index_type(a.componentType) || a.componentType == TINYGLTF_COMPONENT_TYPE_FLOAT))
      fail(path, what + " is not an unsigned byte/short/int or float SCALAR accessor");
    // A normalized accessor means fractions in [0, 1], not labels.
    if (a.normalized) fail(path, what + " is normalized; labels must be plain integers");
    // Only a count equal to POSITION's lines the labels up with vertices.
    const auto position = prim.attributes.find("POSITION");
    if (position != prim.attributes.end() && position->second >= 0 &&
        static_cast<size_t>(position->second) < model.accessors.size() &&
        model.accessors[static_cast<size_t>(position->second)].count != a.count)
      fail(path, what + " has " + std::to_string(a.count) + " elements, POSITION has " +
                     std::to_string(model.accessors[static_cast<size_t>(position->second)].count));

    for (const double value : read_accessor(model, index, path)) {
      // NaN fails every comparison, so it is caught here too.
      if (!(value >= 0.0 && value <= static_cast<double>(std::numeric_limits<int>::max()) &&
            value == std::floor(value))) {
        std::ostringstream shown;
        shown << std::setprecision(10) << value;
        fail(path, attribute + " vertex " + std::to_string(labels.size()) + " has label " + shown.str() +
                       ", not a whole number in 0.." + std::to_string(std::numeric_limits<int>::max()));
      }
      labels.push_back(static_cast<int>(value));
    }
  }
  return Eigen::Map<const Eigen::VectorXi>(labels.data(), static_cast<Eigen::Index>(labels.size()));
}

void write_glb(const BlendshapeSet& set, const std::string& path) {
  validate_blendshape_set(set, path);
  const tinygltf::Model model = build_model(set, path);
  std::ostringstream glb;
  bool serialised = false;
  try {
    tinygltf::TinyGLTF writer;
    serialised = writer.WriteGltfSceneToStream(&model, glb, false, true);
  } catch (const std::exception& e) {
    // nlohmann::json throws on a name that is not valid UTF-8.
    fail(path, "cannot write: " + one_line(e.what()));
  }
  if (!serialised) fail(path, "cannot write: tinygltf could not serialise the model");
  // Temporary file beside `path`, renamed once complete: no half-written GLB.
  write_text_atomically(path, glb.str());
}

}  // namespace keysmith
