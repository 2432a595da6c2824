// glTF container and JSON parsing, and accessor decoding from the file.
//
// The JSON is parsed with nlohmann::json, as tinygltf does, and the same
// fields are required with the same types as tinygltf required them (an
// optional field of the wrong type is ignored, and what tinygltf dropped is
// dropped), so that a file reads as it read through tinygltf. Unlike
// tinygltf, no buffer is loaded: every accessor is read from its file with
// pread when decoded.
#include "host/io/gltf_document.h"

#include <Eigen/Geometry>
#include <cmath>

#include <tiny_gltf.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "host/core/errors.h"
#include "host/core/input_file.h"

namespace keysmith::gltf {

namespace {

using json = nlohmann::json;

[[noreturn]] void fail(const std::string& path, const std::string& cause) { throw InputError(path + ": " + cause); }

// nlohmann's messages are one line already; keep ours one line whatever the
// library says.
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

// A file opened once, read with pread (no shared offset, so safe from several
// threads), closed with the document.
class File {
 public:
  File(std::string path, int fd, std::uint64_t size) : path_(std::move(path)), fd_(fd), size_(size) {}
  ~File() { ::close(fd_); }
  File(const File&) = delete;
  File& operator=(const File&) = delete;

  const std::string& path() const { return path_; }
  std::uint64_t size() const { return size_; }

  // Reads exactly `n` bytes at `offset`; returns "" or why it could not.
  std::string read(std::uint64_t offset, size_t n, unsigned char* out) const {
    while (n > 0) {
      const ssize_t got = ::pread(fd_, out, n, static_cast<off_t>(offset));
      if (got < 0) {
        if (errno == EINTR) continue;
        return std::strerror(errno);
      }
      if (got == 0) return "unexpected end of file (did it change since it was opened?)";
      out += got;
      n -= static_cast<size_t>(got);
      offset += static_cast<std::uint64_t>(got);
    }
    return "";
  }

 private:
  std::string path_;
  int fd_;
  std::uint64_t size_;
};

// Opens `file` for reading (a regular file only: input_file.h); throws
// InputError "<path>: <what>cannot open file: <reason>".
std::shared_ptr<const File> open_file(const std::string& file, const std::string& path, const std::string& what) {
  std::uint64_t size = 0;
  std::string why;
  const int fd = open_regular_file(file, size, why);
  if (fd < 0) fail(path, what + "cannot open file: " + why);
  return std::make_shared<const File>(file, fd, size);
}

// Arrays and objects nested deeper than this are refused: glTF itself nests
// six levels, and what tools write into `extras` a few more; a deeper file
// is damaged or hostile (a JSON tree is walked recursively when dropped and
// dumped, so depth costs stack).
constexpr int kMaxJsonDepth = 256;

// Whether the JSON text nests arrays and objects deeper than `limit`
// (brackets inside strings do not count).
bool nests_deeper_than(const std::string& text, int limit) {
  int depth = 0;
  bool in_string = false;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (c == '\\')
        ++i;
      else if (c == '"')
        in_string = false;
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > limit) return true;
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return false;
}

std::uint32_t read_u32(const unsigned char* p) {
  // GLB is little-endian, as is every machine this runs on.
  std::uint32_t v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

// Percent-decoding of a relative URI reference (RFC 3986); a malformed escape
// is kept as written.
std::string percent_decoded(const std::string& uri) {
  const auto hex = [](char c) -> int {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  };
  std::string out;
  for (size_t i = 0; i < uri.size(); ++i) {
    if (uri[i] == '%' && i + 2 < uri.size() && hex(uri[i + 1]) >= 0 && hex(uri[i + 2]) >= 0) {
      out += static_cast<char>(hex(uri[i + 1]) * 16 + hex(uri[i + 2]));
      i += 2;
    } else {
      out += uri[i];
    }
  }
  return out;
}

// ---------------------------------------------------------------- JSON fields

// Field access with tinygltf's rules: required fields must be present with
// the right type; optional fields of another type are ignored.
class Fields {
 public:
  Fields(const std::string& path, bool binary) : path_(path), prefix_(binary ? "invalid GLB: " : "invalid glTF: ") {}

  [[noreturn]] void bad(const std::string& cause) const { fail(path_, prefix_ + cause); }

  const json& object(const json& value, const std::string& what) const {
    if (!value.is_object()) bad(what + " is not a JSON object");
    return value;
  }

  // The array `key` of `o`, or nullptr when absent or not an array (tinygltf
  // skips those).
  static const json* array(const json& o, const char* key) {
    const auto it = o.find(key);
    return it != o.end() && it->is_array() ? &*it : nullptr;
  }

  std::uint64_t need_unsigned(const json& o, const char* key, const std::string& what) const {
    const auto it = o.find(key);
    if (it == o.end()) bad(what + " has no '" + key + "'");
    if (!it->is_number_unsigned()) bad(what + " '" + key + "' is not a non-negative integer");
    return it->get<std::uint64_t>();
  }

  static std::uint64_t opt_unsigned(const json& o, const char* key, std::uint64_t fallback) {
    const auto it = o.find(key);
    return it != o.end() && it->is_number_unsigned() ? it->get<std::uint64_t>() : fallback;
  }

  int need_int(const json& o, const char* key, const std::string& what) const {
    const auto it = o.find(key);
    if (it == o.end()) bad(what + " has no '" + key + "'");
    const std::optional<int> v = as_int(*it);
    if (!v) bad(what + " '" + key + "' is not an integer");
    return *v;
  }

  static int opt_int(const json& o, const char* key, int fallback) {
    const auto it = o.find(key);
    if (it == o.end()) return fallback;
    return as_int(*it).value_or(fallback);
  }

  static bool opt_bool(const json& o, const char* key, bool fallback) {
    const auto it = o.find(key);
    return it != o.end() && it->is_boolean() ? it->get<bool>() : fallback;
  }

  static std::string opt_string(const json& o, const char* key) {
    const auto it = o.find(key);
    return it != o.end() && it->is_string() ? it->get<std::string>() : std::string();
  }

  // A JSON integer within int's range.
  static std::optional<int> as_int(const json& v) {
    if (v.is_number_unsigned()) {
      const auto u = v.get<std::uint64_t>();
      if (u <= static_cast<std::uint64_t>(std::numeric_limits<int>::max())) return static_cast<int>(u);
      return std::nullopt;
    }
    if (v.is_number_integer()) {
      const auto i = v.get<std::int64_t>();
      if (i >= std::numeric_limits<int>::min() && i <= std::numeric_limits<int>::max()) return static_cast<int>(i);
    }
    return std::nullopt;
  }

 private:
  const std::string& path_;
  std::string prefix_;
};

// Whether tinygltf would read `v` as no value at all: null, or an object or
// array holding nothing but such values (tinygltf drops null members and
// elements, and keeps an empty object or array as null).
bool tinygltf_null(const json& v) {
  if (v.is_null() || v.is_discarded() || v.is_binary()) return true;
  if (v.is_object() || v.is_array()) {
    for (const json& element : v)
      if (!tinygltf_null(element)) return false;
    return true;
  }
  return false;
}

// extras.targetNames of a mesh or primitive, if present, read as tinygltf's
// Value reads it (null names are dropped).
std::optional<std::vector<std::string>> target_names(const json& o, const std::string& path, const std::string& what) {
  const auto extras = o.find("extras");
  if (extras == o.end() || !extras->is_object() || tinygltf_null(*extras)) return std::nullopt;
  const auto list = extras->find("targetNames");
  if (list == extras->end() || tinygltf_null(*list)) return std::nullopt;
  if (!list->is_array()) fail(path, what + ".extras.targetNames is not an array");
  std::vector<std::string> names;
  for (const json& name : *list) {
    if (tinygltf_null(name)) continue;
    if (!name.is_string())
      fail(path, what + ".extras.targetNames[" + std::to_string(names.size()) + "] is not a string");
    names.push_back(name.get<std::string>());
  }
  return names;
}

int accessor_type(const std::string& type) {
  if (type == "SCALAR") return TINYGLTF_TYPE_SCALAR;
  if (type == "VEC2") return TINYGLTF_TYPE_VEC2;
  if (type == "VEC3") return TINYGLTF_TYPE_VEC3;
  if (type == "VEC4") return TINYGLTF_TYPE_VEC4;
  if (type == "MAT2") return TINYGLTF_TYPE_MAT2;
  if (type == "MAT3") return TINYGLTF_TYPE_MAT3;
  if (type == "MAT4") return TINYGLTF_TYPE_MAT4;
  return 0;
}

bool is_index_type(int component_type) {
  return component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
         component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT ||
         component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
}

// Converts `count` elements of `components` values of type T, `stride` bytes
// apart, to double. Positions are float and indices unsigned; plan() refuses
// the other types, which would read as NaN here.
template <class T>
void convert(const unsigned char* base, std::uint64_t stride, std::uint64_t count, int components, double* out) {
  for (std::uint64_t i = 0; i < count; ++i)
    for (int c = 0; c < components; ++c) {
      T v;
      std::memcpy(&v, base + i * stride + static_cast<std::uint64_t>(c) * sizeof(T), sizeof v);
      *out++ = static_cast<double>(v);
    }
}

}  // namespace

// Where a buffer's bytes are: a range of an open file (the GLB's BIN chunk,
// an external .bin), or memory (a decoded data: URI).
struct Document::Buffer {
  std::uint64_t byte_length = 0;
  std::shared_ptr<const File> file;
  std::uint64_t file_offset = 0;
  std::vector<unsigned char> memory;
};

Document::~Document() = default;

namespace {

// The JSON text of a .glb or .gltf file, and where a GLB's BIN chunk lies.
struct Container {
  bool binary = false;
  std::string text;
  bool has_bin = false;
  std::uint64_t bin_offset = 0, bin_size = 0;
};

Container read_container(const File& file, const std::string& path) {
  const std::uint64_t size = file.size();
  // The GLB container, checked as tinygltf checks it; "binary" is decided by
  // the magic, not the extension, as tinygltf's callers here always did.
  unsigned char header[20] = {};
  const size_t header_bytes = static_cast<size_t>(std::min<std::uint64_t>(size, sizeof header));
  if (const std::string why = file.read(0, header_bytes, header); !why.empty()) fail(path, "cannot read file: " + why);
  const bool binary = header_bytes >= 4 && std::memcmp(header, "glTF", 4) == 0;
  const Fields fields(path, binary);

  Container c;
  c.binary = binary;
  std::string& text = c.text;
  std::uint64_t &bin_offset = c.bin_offset, &bin_size = c.bin_size;
  bool& has_bin = c.has_bin;
  if (binary) {
    if (size < 20) fields.bad("the file has " + std::to_string(size) + " bytes, too few for a GLB header");
    if (const std::uint32_t version = read_u32(header + 4); version != 2)
      fields.bad("GLB container version " + std::to_string(version) + "; only version 2 (glTF 2.0) is read");
    const std::uint64_t length = read_u32(header + 8);
    const std::uint64_t json_length = read_u32(header + 12);
    const std::uint32_t json_type = read_u32(header + 16);
    const std::uint64_t json_end = 20 + json_length;
    if (length > size)
      fields.bad("the header says " + std::to_string(length) + " bytes, the file has " + std::to_string(size) +
                 " (truncated?)");
    if (json_length < 1 || json_end > length || json_type != 0x4E4F534A)
      fields.bad("the first chunk is not a JSON chunk inside the file");
    if (json_end < length) {
      // A BIN chunk: 8 bytes of chunk header, then at least 4 of data.
      if (json_end + 12 > length) fields.bad("no room for the BIN chunk after the JSON chunk");
      unsigned char chunk[8];
      if (const std::string why = file.read(json_end, sizeof chunk, chunk); !why.empty())
        fail(path, "cannot read file: " + why);
      bin_size = read_u32(chunk);
      if (bin_size < 4 || bin_size % 4 != 0)
        fields.bad("the BIN chunk length " + std::to_string(bin_size) + " is not a positive multiple of 4");
      if (json_end + 8 + bin_size > length) fields.bad("the BIN chunk extends past the end of the GLB");
      if (read_u32(chunk + 4) != 0x004E4942) fields.bad("the second chunk is not a BIN chunk");
      bin_offset = json_end + 8;
      has_bin = true;
    }
    text.resize(static_cast<size_t>(json_length));
    if (const std::string why = file.read(20, text.size(), reinterpret_cast<unsigned char*>(text.data())); !why.empty())
      fail(path, "cannot read file: " + why);
  } else {
    text.resize(static_cast<size_t>(size));
    if (const std::string why = file.read(0, text.size(), reinterpret_cast<unsigned char*>(text.data())); !why.empty())
      fail(path, "cannot read file: " + why);
  }

  return c;
}

std::vector<BufferView> read_views(const json& root, const Fields& fields) {
  std::vector<BufferView> views_;
  if (const json* list = Fields::array(root, "bufferViews"))
    for (size_t v = 0; v < list->size(); ++v) {
      const std::string what = "bufferView " + std::to_string(v);
      const json& o = fields.object((*list)[v], what);
      BufferView view;
      view.buffer = fields.need_int(o, "buffer", what);
      view.byte_offset = Fields::opt_unsigned(o, "byteOffset", 0);
      view.byte_length = fields.need_unsigned(o, "byteLength", what);
      view.byte_stride = Fields::opt_unsigned(o, "byteStride", 0);
      if (view.byte_stride > 252 || view.byte_stride % 4 != 0)
        fields.bad(what + " has byteStride " + std::to_string(view.byte_stride) + ", not a multiple of 4 up to 252");
      views_.push_back(view);
    }

  return views_;
}

std::vector<Accessor> read_accessors(const json& root, const Fields& fields) {
  std::vector<Accessor> accessors_;
  if (const json* list = Fields::array(root, "accessors"))
    for (size_t a = 0; a < list->size(); ++a) {
      const std::string what = "accessor " + std::to_string(a);
      const json& o = fields.object((*list)[a], what);
      Accessor accessor;
      accessor.buffer_view = Fields::opt_int(o, "bufferView", -1);
      accessor.byte_offset = Fields::opt_unsigned(o, "byteOffset", 0);
      accessor.normalized = Fields::opt_bool(o, "normalized", false);
      const std::uint64_t component_type = fields.need_unsigned(o, "componentType", what);
      if (component_type < TINYGLTF_COMPONENT_TYPE_BYTE || component_type > TINYGLTF_COMPONENT_TYPE_DOUBLE)
        fields.bad(what + " has an invalid componentType " + std::to_string(component_type));
      accessor.component_type = static_cast<int>(component_type);
      accessor.count = fields.need_unsigned(o, "count", what);
      const auto type = o.find("type");
      if (type == o.end() || !type->is_string()) fields.bad(what + " has no 'type' string");
      accessor.type = accessor_type(type->get<std::string>());
      if (accessor.type == 0) fields.bad(what + " has an unsupported type '" + type->get<std::string>() + "'");
      if (const auto sparse = o.find("sparse"); sparse != o.end()) {
        const std::string sparse_what = what + " sparse";
        const json& s = fields.object(*sparse, sparse_what);
        const auto indices = s.find("indices");
        const auto values = s.find("values");
        if (indices == s.end()) fields.bad(sparse_what + " has no 'indices'");
        if (values == s.end()) fields.bad(sparse_what + " has no 'values'");
        Accessor::Sparse& sp = accessor.sparse;
        sp.present = true;
        sp.count = fields.need_int(s, "count", sparse_what);
        sp.indices_view = fields.need_int(*indices, "bufferView", sparse_what + " indices");
        sp.indices_offset = Fields::opt_int(*indices, "byteOffset", 0);
        sp.indices_component_type = fields.need_int(*indices, "componentType", sparse_what + " indices");
        sp.values_view = fields.need_int(*values, "bufferView", sparse_what + " values");
        sp.values_offset = Fields::opt_int(*values, "byteOffset", 0);
      }
      accessors_.push_back(accessor);
    }

  return accessors_;
}

// Every mesh, in file order.
std::vector<Mesh> read_meshes(const json& root, const Fields& fields, const std::string& path) {
  std::vector<Mesh> out;
  const json* meshes = Fields::array(root, "meshes");
  for (size_t number = 0; meshes && number < meshes->size(); ++number) {
    const json& m = fields.object((*meshes)[number], "mesh " + std::to_string(number));
    Mesh mesh;
    mesh.name = Fields::opt_string(m, "name");
    mesh.target_names = target_names(m, path, "mesh");
    if (const auto extras = m.find("extras"); extras != m.end() && extras->is_object()) {
      json kept = *extras;
      kept.erase("targetNames");
      if (!kept.empty()) mesh.extras = kept.dump();
    }
    if (const json* primitives = Fields::array(m, "primitives"))
      for (const json& o : *primitives) {
        // tinygltf drops a primitive without an attributes object of
        // integers, and a morph target that is not an object, and ignores a
        // target attribute that is not an integer: so does this.
        const auto attributes = o.is_object() ? o.find("attributes") : o.end();
        if (!o.is_object() || attributes == o.end() || !attributes->is_object()) continue;
        Primitive prim;
        bool integers = true;
        for (const auto& [name, value] : attributes->items()) {
          const std::optional<int> index = Fields::as_int(value);
          if (index) prim.attributes[name] = *index;
          integers = integers && index.has_value();
        }
        if (!integers) continue;
        prim.mode = Fields::opt_int(o, "mode", TINYGLTF_MODE_TRIANGLES);
        prim.indices = Fields::opt_int(o, "indices", -1);
        if (const json* targets = Fields::array(o, "targets"))
          for (const json& t : *targets) {
            if (!t.is_object()) continue;
            const auto position = t.find("POSITION"), normal = t.find("NORMAL");
            prim.target_positions.push_back(position == t.end() ? -1 : Fields::as_int(*position).value_or(-1));
            prim.target_normals.push_back(normal == t.end() ? -1 : Fields::as_int(*normal).value_or(-1));
          }
        if (mesh.primitives.empty() && !mesh.target_names) mesh.target_names = target_names(o, path, "primitive 0");
        mesh.primitives.push_back(std::move(prim));
      }
    out.push_back(std::move(mesh));
  }
  return out;
}

// A node's own transform: its matrix (column-major), or T * R * S.
Eigen::Matrix4d node_matrix(const json& o, const Fields& fields, const std::string& what, std::string& spelled) {
  const auto numbers = [&](const char* key, size_t count) -> std::optional<std::vector<double>> {
    const auto it = o.find(key);
    if (it == o.end()) return std::nullopt;
    if (!it->is_array() || it->size() != count)
      fields.bad(what + "." + key + " is not " + std::to_string(count) + " numbers");
    std::vector<double> v;
    for (const json& x : *it) {
      if (!x.is_number() || !std::isfinite(x.get<double>()))
        fields.bad(what + "." + key + " has a value that is not a finite number");
      v.push_back(x.get<double>());
    }
    return v;
  };
  json kept = json::object();
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  if (const auto m = numbers("matrix", 16)) {
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) M(r, c) = (*m)[static_cast<size_t>(4 * c + r)];
    kept["matrix"] = o["matrix"];
  } else {
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity(), R = Eigen::Matrix4d::Identity(), S = Eigen::Matrix4d::Identity();
    if (const auto t = numbers("translation", 3)) {
      T.block<3, 1>(0, 3) = Eigen::Vector3d((*t)[0], (*t)[1], (*t)[2]);
      kept["translation"] = o["translation"];
    }
    if (const auto q = numbers("rotation", 4)) {
      Eigen::Quaterniond quaternion((*q)[3], (*q)[0], (*q)[1], (*q)[2]);  // glTF: x, y, z, w
      if (quaternion.norm() < 1e-6) fields.bad(what + ".rotation is not a unit quaternion");
      R.block<3, 3>(0, 0) = quaternion.normalized().toRotationMatrix();
      kept["rotation"] = o["rotation"];
    }
    if (const auto sc = numbers("scale", 3)) {
      S.diagonal().head<3>() = Eigen::Vector3d((*sc)[0], (*sc)[1], (*sc)[2]);
      kept["scale"] = o["scale"];
    }
    M = T * R * S;
  }
  spelled = kept.empty() ? "" : kept.dump();
  return M;
}

}  // namespace

Document::Document(const std::string& path) : path_(path) {
  const std::shared_ptr<const File> file = open_file(path, path, "");
  Container c = read_container(*file, path);
  const bool binary = c.binary, has_bin = c.has_bin;
  const std::uint64_t bin_offset = c.bin_offset, bin_size = c.bin_size;
  const Fields fields(path, binary);

  // Only what is needed is kept; the JSON tree goes at the end of this scope.
  if (nests_deeper_than(c.text, kMaxJsonDepth))
    fields.bad("the JSON is nested more than " + std::to_string(kMaxJsonDepth) + " levels deep");
  json root;
  try {
    root = json::parse(c.text.begin(), c.text.end());
  } catch (const std::exception& e) {
    fields.bad(one_line(e.what()));
  }
  std::string().swap(c.text);
  if (!root.is_object()) fields.bad("the JSON is not an object");
  {
    const auto asset = root.find("asset");
    const bool has_version = asset != root.end() && asset->is_object() && asset->find("version") != asset->end() &&
                             asset->find("version")->is_string();
    if (!has_version) fields.bad("asset.version is missing");
    if (const auto extras = asset->find("extras"); extras != asset->end()) asset_extras_ = extras->dump();
  }

  const std::string base = std::filesystem::path(path).parent_path().string();
  if (const json* list = Fields::array(root, "buffers"))
    for (size_t b = 0; b < list->size(); ++b) {
      const std::string what = "buffer " + std::to_string(b);
      const json& o = fields.object((*list)[b], what);
      Buffer buffer;
      buffer.byte_length = fields.need_unsigned(o, "byteLength", what);
      const std::string uri = Fields::opt_string(o, "uri");
      if (binary && uri.empty()) {
        // tinygltf gives every buffer without a uri the BIN chunk.
        if (!has_bin) fields.bad(what + " has no uri and the file has no BIN chunk");
        if (buffer.byte_length > bin_size)
          fields.bad(what + " has byteLength " + std::to_string(buffer.byte_length) + ", the BIN chunk has " +
                     std::to_string(bin_size) + " bytes");
        buffer.file = file;
        buffer.file_offset = bin_offset;
      } else if (tinygltf::IsDataURI(uri)) {
        std::string mime;
        if (!tinygltf::DecodeDataURI(&buffer.memory, mime, uri, static_cast<size_t>(buffer.byte_length), true))
          fields.bad(what + " has a data: URI that does not decode to its byteLength " +
                     std::to_string(buffer.byte_length));
      } else if (uri.empty()) {
        fields.bad(what + " has no uri");
      } else {
        const std::string name = percent_decoded(uri);
        // Only files in the glTF's own folder or below: a buffer URI may not
        // make keysmith read (or report the size of) any other file.
        const std::filesystem::path relative = std::filesystem::path(name).lexically_normal();
        if (relative.has_root_path() || relative.empty() || *relative.begin() == "..")
          fields.bad(what + " '" + name + "' is outside the glTF file's folder");
        const std::string external = base.empty() ? name : (std::filesystem::path(base) / name).string();
        buffer.file = open_file(external, path, what + " '" + name + "': ");
        if (buffer.file->size() != buffer.byte_length)
          fields.bad(what + " '" + name + "' has " + std::to_string(buffer.file->size()) +
                     " bytes, its byteLength is " + std::to_string(buffer.byte_length));
      }
      buffers_.push_back(std::move(buffer));
    }

  views_ = read_views(root, fields);
  accessors_ = read_accessors(root, fields);
  meshes_ = read_meshes(root, fields, path);
  if (const json* list = Fields::array(root, "nodes")) {
    for (size_t n = 0; n < list->size(); ++n) {
      const std::string what = "node " + std::to_string(n);
      const json& o = fields.object((*list)[n], what);
      Node node;
      node.name = Fields::opt_string(o, "name");
      node.mesh = Fields::opt_int(o, "mesh", -1);
      node.local = node_matrix(o, fields, what, node.transform_json);
      nodes_.push_back(std::move(node));
    }
    for (size_t n = 0; n < list->size(); ++n)
      if (const json* children = Fields::array((*list)[n], "children"))
        for (const json& child : *children) {
          const std::optional<int> k = Fields::as_int(child);
          if (!k || *k < 0 || static_cast<size_t>(*k) >= nodes_.size() || nodes_[static_cast<size_t>(*k)].parent >= 0 ||
              static_cast<size_t>(*k) == n)
            fields.bad("node " + std::to_string(n) + " has a child that is not a node of its own");
          nodes_[static_cast<size_t>(*k)].parent = static_cast<int>(n);
        }
  }
}

std::optional<MeshNode> Document::node_of(int mesh) const {
  for (size_t n = 0; n < nodes_.size(); ++n) {
    if (nodes_[n].mesh != mesh) continue;
    MeshNode out;
    out.node = static_cast<int>(n);
    out.name = nodes_[n].name;
    out.transform_json = nodes_[n].transform_json;
    out.world = nodes_[n].local;
    // Up the parents; a cycle (a node its own ancestor) is refused, not followed.
    size_t steps = 0;
    for (int p = nodes_[n].parent; p >= 0; p = nodes_[static_cast<size_t>(p)].parent) {
      if (++steps > nodes_.size()) throw InputError(path_ + ": invalid glTF: the node hierarchy has a cycle");
      out.world = nodes_[static_cast<size_t>(p)].local * out.world;
      if (!nodes_[static_cast<size_t>(p)].local.isIdentity(0.0)) out.has_parent_transform = true;
    }
    return out;
  }
  return std::nullopt;
}

ByteRun Document::element_run(int view, std::uint64_t offset, int component_type, int components, std::uint64_t count,
                              bool honour_stride, const std::string& what) const {
  const int component_size = tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(component_type));
  if (component_size <= 0 || component_type == TINYGLTF_COMPONENT_TYPE_DOUBLE)
    fail(path_, what + " has unsupported componentType " + std::to_string(component_type));
  const std::uint64_t element_size =
      static_cast<std::uint64_t>(component_size) * static_cast<std::uint64_t>(components);
  const BufferView* bv =
      (view >= 0 && static_cast<size_t>(view) < views_.size()) ? &views_[static_cast<size_t>(view)] : nullptr;
  // Sparse index and value views are tightly packed by definition; only
  // vertex-attribute views may be interleaved.
  const std::uint64_t stride = (honour_stride && bv && bv->byte_stride != 0) ? bv->byte_stride : element_size;
  if (stride < element_size)
    fail(path_, what + " has byteStride " + std::to_string(stride) + " below its element size");
  if (!bv) fail(path_, what + " refers to missing bufferView " + std::to_string(view));
  if (bv->buffer < 0 || static_cast<size_t>(bv->buffer) >= buffers_.size())
    fail(path_, "bufferView " + std::to_string(view) + " refers to missing buffer " + std::to_string(bv->buffer));
  // The buffer's byteLength was checked against the bytes really there (BIN
  // chunk, file, decoded URI) at open, so this keeps every read in the file.
  const std::uint64_t buffer_length = buffers_[static_cast<size_t>(bv->buffer)].byte_length;
  if (bv->byte_offset > buffer_length || bv->byte_length > buffer_length - bv->byte_offset)
    fail(path_, "bufferView " + std::to_string(view) + " extends past the end of its buffer");
  // Written with divisions so that absurd counts or strides cannot overflow.
  if (count > 0 && (offset > bv->byte_length || bv->byte_length - offset < element_size ||
                    (count - 1) > (bv->byte_length - offset - element_size) / stride))
    fail(path_, what + " reads past the end of bufferView " + std::to_string(view));
  ByteRun run;
  run.buffer = bv->buffer;
  run.offset = bv->byte_offset + offset;
  run.stride = stride;
  run.element_size = element_size;
  run.count = count;
  run.component_type = component_type;
  run.components = components;
  return run;
}

AccessorPlan Document::plan(int index) const {
  if (index < 0 || static_cast<size_t>(index) >= accessors_.size())
    fail(path_, "missing accessor " + std::to_string(index));
  const Accessor& a = accessors_[static_cast<size_t>(index)];
  const std::string what = "accessor " + std::to_string(index);
  const int components = tinygltf::GetNumComponentsInType(static_cast<std::uint32_t>(a.type));
  if (components <= 0) fail(path_, what + " has unsupported type " + std::to_string(a.type));
  // Vertex and index counts end up in int; a larger count is a corrupt file,
  // refused before anything is allocated for it.
  if (a.count > static_cast<std::uint64_t>(std::numeric_limits<int>::max()) / static_cast<std::uint64_t>(components))
    fail(path_, what + " has an implausible count " + std::to_string(a.count));

  // An accessor without a bufferView is zeros (then its sparse values): it
  // costs memory the file does not hold, so it may not be larger than all of
  // the file's buffers together (a morph target's sparse accessor is as large
  // as the base positions, which are in a buffer).
  if (a.buffer_view < 0) {
    const int component_size = tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(a.component_type));
    std::uint64_t buffered = 0;
    for (const Buffer& b : buffers_) buffered += b.byte_length;
    if (component_size > 0 &&
        a.count > buffered / (static_cast<std::uint64_t>(components) * static_cast<std::uint64_t>(component_size)))
      fail(path_, what + " has no bufferView and " + std::to_string(a.count) +
                      " elements: more than the file's buffers hold (" + std::to_string(buffered) + " bytes)");
  }

  AccessorPlan plan;
  plan.index = index;
  plan.count = a.count;
  plan.components = components;
  if (a.buffer_view >= 0)
    plan.dense = element_run(a.buffer_view, a.byte_offset, a.component_type, components, a.count, true, what);
  if (a.sparse.present) {
    if (a.sparse.count < 0) fail(path_, what + " has a negative sparse count");
    const auto n = static_cast<std::uint64_t>(a.sparse.count);
    if (!is_index_type(a.sparse.indices_component_type))
      fail(path_, what + " has sparse indices of unsupported componentType " +
                      std::to_string(a.sparse.indices_component_type));
    if (a.sparse.indices_offset < 0 || a.sparse.values_offset < 0)
      fail(path_, what + " has a negative sparse byteOffset");
    plan.sparse_indices = element_run(a.sparse.indices_view, static_cast<std::uint64_t>(a.sparse.indices_offset),
                                      a.sparse.indices_component_type, 1, n, false, what + " sparse indices");
    plan.sparse_values = element_run(a.sparse.values_view, static_cast<std::uint64_t>(a.sparse.values_offset),
                                     a.component_type, components, n, false, what + " sparse values");
  }
  return plan;
}

void Document::read_run(const ByteRun& run, double* out, const std::string& context) const {
  if (run.count == 0) return;
  const Buffer& buffer = buffers_[static_cast<size_t>(run.buffer)];
  const std::uint64_t span = (run.count - 1) * run.stride + run.element_size;
  std::vector<unsigned char> bytes;
  const unsigned char* base = nullptr;
  if (buffer.file) {
    bytes.resize(static_cast<size_t>(span));
    if (const std::string why = buffer.file->read(buffer.file_offset + run.offset, bytes.size(), bytes.data());
        !why.empty())
      fail(path_, "cannot read " + buffer.file->path() + ": " + why + (context.empty() ? "" : ", in " + context));
    base = bytes.data();
  } else {
    base = buffer.memory.data() + run.offset;
  }
  switch (run.component_type) {
    case TINYGLTF_COMPONENT_TYPE_FLOAT: convert<float>(base, run.stride, run.count, run.components, out); break;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
      convert<std::uint32_t>(base, run.stride, run.count, run.components, out);
      break;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      convert<std::uint16_t>(base, run.stride, run.count, run.components, out);
      break;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      convert<std::uint8_t>(base, run.stride, run.count, run.components, out);
      break;
    default:
      // Signed types: the callers refuse them before decoding, so they read as NaN.
      std::fill(out, out + run.count * static_cast<std::uint64_t>(run.components),
                std::numeric_limits<double>::quiet_NaN());
  }
}

std::vector<double> Document::read(const AccessorPlan& plan, const std::string& context) const {
  const auto components = static_cast<std::uint64_t>(plan.components);
  std::vector<double> values(static_cast<size_t>(plan.count * components), 0.0);
  if (plan.dense) read_run(*plan.dense, values.data(), context);
  if (plan.sparse_indices && plan.sparse_values) {
    const std::uint64_t n = plan.sparse_indices->count;
    std::vector<double> indices(static_cast<size_t>(n)), sparse(static_cast<size_t>(n * components));
    read_run(*plan.sparse_indices, indices.data(), context);
    read_run(*plan.sparse_values, sparse.data(), context);
    for (std::uint64_t j = 0; j < n; ++j) {
      const auto element = static_cast<std::uint64_t>(indices[static_cast<size_t>(j)]);
      if (j > 0 && !(indices[static_cast<size_t>(j)] > indices[static_cast<size_t>(j - 1)]))
        fail(path_, "accessor " + std::to_string(plan.index) + " sparse indices are not strictly increasing (" +
                        std::to_string(static_cast<std::uint64_t>(indices[static_cast<size_t>(j - 1)])) + " then " +
                        std::to_string(element) + ", glTF 2.0 requires increasing indices)" +
                        (context.empty() ? "" : ", in " + context));
      if (element >= plan.count)
        fail(path_, "accessor " + std::to_string(plan.index) + " sparse index " + std::to_string(element) +
                        " is out of range (count " + std::to_string(plan.count) + ")" +
                        (context.empty() ? "" : ", in " + context));
      for (std::uint64_t c = 0; c < components; ++c)
        values[static_cast<size_t>(element * components + c)] = sparse[static_cast<size_t>(j * components + c)];
    }
  }
  return values;
}

}  // namespace keysmith::gltf
