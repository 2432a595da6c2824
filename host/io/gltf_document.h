// The parts of a glTF 2.0 file (.glb or .gltf) that keysmith reads, parsed
// once, with each accessor's bytes read from the file only when decoded.
// Internal to host/io: the glTF shape source (gltf_io.cpp) and the vertex-label
// reader (gltf_labels.cpp) share it, so that a file is checked and decoded in
// one way.
//
// Opening reads the GLB header and JSON chunk (or the .gltf text), parses the
// JSON with nlohmann::json and keeps only the tables below; buffers stay in
// their files (the GLB's BIN chunk, external .bin files), opened once and
// read with pread, which is safe from several threads. Buffers embedded as
// data: URIs are decoded into memory at open: they are small by nature.
//
// Component and accessor types are tinygltf's codes, which are glTF's
// numbers (TINYGLTF_COMPONENT_TYPE_FLOAT = 5126, TINYGLTF_TYPE_VEC3 = 3).
// Errors are InputError "<path>: <cause>"; a malformed JSON document is
// "<path>: invalid GLB: <cause>" or "<path>: invalid glTF: <cause>".
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace keysmith::gltf {

struct BufferView {
  int buffer = -1;
  std::uint64_t byte_offset = 0;
  std::uint64_t byte_length = 0;
  std::uint64_t byte_stride = 0;  // 0: tightly packed
};

struct Accessor {
  int buffer_view = -1;  // -1: all zeros, then the sparse entries
  std::uint64_t byte_offset = 0;
  int component_type = 0;
  int type = 0;
  std::uint64_t count = 0;
  bool normalized = false;
  struct Sparse {
    bool present = false;
    // Signed, as in the file, so that a negative value is reported.
    std::int64_t count = 0;
    int indices_view = -1;
    std::int64_t indices_offset = 0;
    int indices_component_type = 0;
    int values_view = -1;
    std::int64_t values_offset = 0;
  } sparse;
};

struct Primitive {
  int mode = 4;      // TINYGLTF_MODE_TRIANGLES
  int indices = -1;  // -1: not indexed
  std::map<std::string, int> attributes;
  std::vector<int> target_positions;  // per morph target, its POSITION accessor or -1
  std::vector<int> target_normals;    // per morph target, its NORMAL accessor or -1
};

struct Mesh {
  std::string name;    // "" when the file gives none
  std::string extras;  // mesh.extras as compact JSON text without targetNames; "" when none
  std::vector<Primitive> primitives;
  // mesh.extras.targetNames, else primitive 0's extras.targetNames (the one
  // looked at only when the mesh has none), else nullopt. Null entries are
  // dropped, as tinygltf drops them.
  std::optional<std::vector<std::string>> target_names;
};

// A node that shows a mesh: its name, and where it puts the mesh.
struct MeshNode {
  int node = -1;
  std::string name;  // "" when the file gives none
  // Mesh coordinates to the scene's: the node's transform after its
  // parents' (column vectors, homogeneous).
  Eigen::Matrix4d world = Eigen::Matrix4d::Identity();
  // The node's own transform as the file spells it, JSON members ("matrix"
  // or "translation", "rotation", "scale"), for writing it back; "" for none.
  std::string transform_json;
  bool has_parent_transform = false;  // a parent moves it too (world is not its own transform)
};

// `count` elements of `element_size` bytes, `stride` apart, from byte
// `offset` of buffer `buffer`: a range already checked against its
// bufferView, the view's buffer and the bytes really there.
struct ByteRun {
  int buffer = -1;
  std::uint64_t offset = 0;
  std::uint64_t stride = 0;
  std::uint64_t element_size = 0;
  std::uint64_t count = 0;
  int component_type = 0;
  int components = 0;
};

// Everything needed to decode one accessor, found by Document::plan after
// every structural check, so that decoding can only fail on the data itself.
struct AccessorPlan {
  int index = -1;
  std::uint64_t count = 0;
  int components = 0;
  std::optional<ByteRun> dense;
  std::optional<ByteRun> sparse_indices;  // with sparse_values, or neither
  std::optional<ByteRun> sparse_values;
};

class Document {
 public:
  // Reads and checks the container (GLB header and chunks), the JSON, every
  // buffer (its byteLength against its BIN chunk, file or decoded data URI),
  // bufferView and accessor entry. Does not read accessor data.
  explicit Document(const std::string& path);
  ~Document();
  Document(const Document&) = delete;
  Document& operator=(const Document&) = delete;

  const std::string& path() const { return path_; }
  const std::vector<Accessor>& accessors() const { return accessors_; }
  // Every mesh, in file order.
  const std::vector<Mesh>& meshes() const { return meshes_; }
  // Mesh 0; nullopt when the file has no mesh.
  const Mesh* mesh() const { return meshes_.empty() ? nullptr : &meshes_[0]; }
  // The first node (in node order) that shows mesh `index`, or nullopt when
  // none does (then the mesh is in scene coordinates).
  std::optional<MeshNode> node_of(int mesh) const;
  // asset.extras as compact JSON text; empty when the file has none.
  const std::string& asset_extras() const { return asset_extras_; }

  // The structural checks of read_accessor without reading data: the
  // accessor exists, its type and componentType are supported, its count is
  // plausible (#components x count fits in int), and every byte range it
  // reads (dense and sparse) lies inside its bufferView, the view inside its
  // buffer, and the buffer inside the file.
  AccessorPlan plan(int index) const;

  // The accessor's values, element-major (count x components), as double:
  // the bufferView data, or zeros without one, then the sparse entries. Reads
  // the file. Throws InputError when a sparse index is out of range or the
  // file cannot be read (it shrank since it was opened); `context` (e.g.
  // "morph target 3 'smile'") is added to those messages when not empty.
  std::vector<double> read(const AccessorPlan& plan, const std::string& context = "") const;
  std::vector<double> read_accessor(int index) const { return read(plan(index)); }

  struct Buffer;

 private:
  ByteRun element_run(int view, std::uint64_t offset, int component_type, int components, std::uint64_t count,
                      bool honour_stride, const std::string& what) const;
  void read_run(const ByteRun& run, double* out, const std::string& context) const;

  std::string path_;
  std::vector<Buffer> buffers_;
  std::vector<BufferView> views_;
  std::vector<Accessor> accessors_;
  std::vector<Mesh> meshes_;
  struct Node {
    std::string name;
    int mesh = -1;
    int parent = -1;
    Eigen::Matrix4d local = Eigen::Matrix4d::Identity();
    std::string transform_json;
  };
  std::vector<Node> nodes_;
  std::string asset_extras_;
};

}  // namespace keysmith::gltf
