// Streaming GLB writer.
//
// The JSON is spelled as tinygltf's WriteGltfSceneToStream spells a model
// (which write_glb once built): nlohmann::json's compact dump, whose objects
// sort their keys, and each object here is dumped by nlohmann::json itself,
// so numbers (float32 min/max widened to double, the 0.0 weights) are spelled
// as tinygltf spelled them. Only the order of the top-level members, and of
// the mesh's and targets' members, is written by hand, in sorted order.
//
// The binary chunk's data go to an unlinked temporary file as shapes arrive
// (so a crash leaves nothing behind either); finish() writes header, JSON and
// BIN chunk header into "<path>.tmp-<pid>", copies the data after them with
// copy_file_range (in the kernel, no user-space buffer) and renames the file
// over `path`.
#include "host/io/glb_writer.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <tiny_gltf.h>
#include <unistd.h>

#include <Eigen/LU>
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

#include "host/core/atomic_file.h"
#include "host/core/errors.h"
#include "host/core/hash.h"
#include "host/core/mesh_ops.h"
#include "host/io/validate.h"

namespace keysmith {

namespace {

using json = nlohmann::json;

[[noreturn]] void fail(const std::string& path, const std::string& cause) { throw InputError(path + ": " + cause); }

std::string one_line(const std::string& text) {
  std::string out;
  for (const char c : text) out += (c == '\n' || c == '\r') ? ' ' : c;
  return out;
}

// Writes all of `bytes`; returns "" or the reason it could not.
std::string write_all(int fd, const void* bytes, size_t n) {
  const auto* p = static_cast<const unsigned char*>(bytes);
  while (n > 0) {
    const ssize_t done = ::write(fd, p, n);
    if (done < 0) {
      if (errno == EINTR) continue;
      return std::strerror(errno);
    }
    p += done;
    n -= static_cast<size_t>(done);
  }
  return "";
}

// Copies bytes [first, first + n) of `in` to the current end of `out`.
std::string copy_all(int in, int out, std::uint64_t n, off_t first = 0) {
  off_t in_offset = first;
  bool kernel_copy = true;
  std::vector<unsigned char> buffer;
  while (n > 0) {
    const size_t chunk = static_cast<size_t>(std::min<std::uint64_t>(n, std::uint64_t{1} << 30));
    if (kernel_copy) {
      const ssize_t done = ::copy_file_range(in, &in_offset, out, nullptr, chunk, 0);
      if (done > 0) {
        n -= static_cast<std::uint64_t>(done);
        continue;
      }
      if (done == 0) return "the temporary data file is shorter than written";
      if (errno == EINTR) continue;
      // Kernels or file systems without it: copy through user space.
      if (errno != ENOSYS && errno != EXDEV && errno != EINVAL && errno != EOPNOTSUPP && errno != EBADF)
        return std::strerror(errno);
      kernel_copy = false;
    }
    buffer.resize(std::min<size_t>(chunk, size_t{1} << 20));
    const ssize_t got = ::pread(in, buffer.data(), buffer.size(), in_offset);
    if (got < 0) {
      if (errno == EINTR) continue;
      return std::strerror(errno);
    }
    if (got == 0) return "the temporary data file is shorter than written";
    if (const std::string why = write_all(out, buffer.data(), static_cast<size_t>(got)); !why.empty()) return why;
    in_offset += got;
    n -= static_cast<std::uint64_t>(got);
  }
  return "";
}

// Seals the file open at `fd` (kSealKey): the hash of its `length` bytes,
// with zeros for the seal's 16 digits at `at`, written there. "" or why it
// failed.
// The hash of the first `length` bytes of the file open at `fd`, with the
// bytes [zero_begin, zero_end) read as the ASCII digit '0' (where a seal's
// digits go); "" in `why` or what failed.
std::uint64_t hash_with_zeroed_digits(int fd, std::uint64_t length, std::uint64_t zero_begin, std::uint64_t zero_end,
                                      std::string& why) {
  Hasher hash;
  std::vector<unsigned char> block(1 << 20);
  for (std::uint64_t done = 0; done < length;) {
    const size_t want = static_cast<size_t>(std::min<std::uint64_t>(block.size(), length - done));
    const ssize_t got = ::pread(fd, block.data(), want, static_cast<off_t>(done));
    if (got <= 0) {
      why = got < 0 ? std::strerror(errno) : "the file ended early";
      return 0;
    }
    const std::uint64_t end = done + static_cast<std::uint64_t>(got);
    for (std::uint64_t b = std::max(done, zero_begin); b < std::min(end, zero_end); ++b)
      block[static_cast<size_t>(b - done)] = '0';
    hash.update(block.data(), static_cast<size_t>(got));
    done = end;
  }
  return hash.digest();
}

std::string seal_file(int fd, std::uint64_t length, std::uint64_t at) {
  std::string why;
  const std::string digits = hex64(hash_with_zeroed_digits(fd, length, at, at + 16, why));
  if (!why.empty()) return why;
  if (::pwrite(fd, digits.data(), digits.size(), static_cast<off_t>(at)) != static_cast<ssize_t>(digits.size()))
    return std::strerror(errno);
  return "";
}

std::uint64_t aligned4(std::uint64_t n) { return (n + 3) / 4 * 4; }

// Float32 copy of V - base (of V without a base), refusing values float32 cannot hold.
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

// Float32 VEC3 accessor without bounds (normals and their deltas).
json vec3_accessor(std::uint64_t element_count) {
  json a = json::object();
  a["componentType"] = TINYGLTF_COMPONENT_TYPE_FLOAT;
  a["count"] = element_count;
  a["type"] = "VEC3";
  return a;
}

// Float32 VEC3 accessor with the exact float32 min/max the validator checks.
json vec3_accessor(const float* xyz, size_t count, bool include_zero, std::uint64_t element_count) {
  float lo[3], hi[3];
  for (int c = 0; c < 3; ++c) {
    lo[c] = include_zero ? 0.0f : std::numeric_limits<float>::infinity();
    hi[c] = include_zero ? 0.0f : -std::numeric_limits<float>::infinity();
  }
  for (size_t i = 0; i < count * 3; ++i) {
    lo[i % 3] = std::min(lo[i % 3], xyz[i]);
    hi[i % 3] = std::max(hi[i % 3], xyz[i]);
  }
  json a = json::object();
  a["componentType"] = TINYGLTF_COMPONENT_TYPE_FLOAT;
  a["count"] = element_count;
  a["min"] = {static_cast<double>(lo[0]), static_cast<double>(lo[1]), static_cast<double>(lo[2])};
  a["max"] = {static_cast<double>(hi[0]), static_cast<double>(hi[1]), static_cast<double>(hi[2])};
  a["type"] = "VEC3";
  return a;
}

// The normal a file stores for a vertex whose own is zero (no triangle, or
// only degenerate ones): glTF wants every normal of unit length.
const Eigen::RowVector3d kFallbackNormal(0.0, 0.0, 1.0);

// A morph attribute's delta (#V x 3 float32) in the smaller of its two forms:
// every vertex (dense), or a sparse accessor listing the vertices that move.
// `bounds`: with the min/max a POSITION accessor must carry.
GlbWriter::Attribute stored_form(std::vector<float> delta, size_t n, bool bounds) {
  GlbWriter::Attribute a;
  for (size_t i = 0; i < n; ++i)
    if (delta[3 * i] != 0.0f || delta[3 * i + 1] != 0.0f || delta[3 * i + 2] != 0.0f)
      a.nonzero.push_back(static_cast<std::uint32_t>(i));
  // glTF requires sparse.count >= 1, so an all-zero delta stores vertex 0's
  // zero explicitly.
  if (a.nonzero.empty()) a.nonzero.push_back(0);
  const size_t index_size = n < 65536 ? 2 : 4;
  const std::uint64_t sparse_bytes = aligned4(a.nonzero.size() * index_size) + a.nonzero.size() * 12;
  const std::uint64_t dense_bytes = n * 12;
  a.dense = dense_bytes <= sparse_bytes;
  if (a.dense) {
    a.nonzero.clear();
    a.accessor = (bounds ? vec3_accessor(delta.data(), n, false, n) : vec3_accessor(n)).dump();
    a.values = std::move(delta);
  } else {
    a.values.reserve(a.nonzero.size() * 3);
    for (const std::uint32_t i : a.nonzero) a.values.insert(a.values.end(), &delta[3 * i], &delta[3 * i] + 3);
    // min/max cover all #V elements, so the implicit zeros count whenever some
    // vertices are left out.
    a.accessor =
        (bounds ? vec3_accessor(a.values.data(), a.nonzero.size(), a.nonzero.size() < n, n) : vec3_accessor(n)).dump();
  }
  return a;
}

// Appends `item` to a comma-separated list that holds `count` items, and counts it.
void append_item(std::string& list, int& count, const std::string& item) {
  if (count++ > 0) list += ',';
  list += item;
}

}  // namespace

struct GlbWriter::Impl {
  std::string path;
  Eigen::MatrixXd neutral;  // the base of every delta
  // Normals are those of the positions the file stores (float32), so that
  // they depend on nothing a reader of the file does not have: a writer fed
  // the deltas of a GLB it wrote (merging shards) writes the same bytes.
  std::vector<double> stored_neutral;  // the neutral as float32 stores it, x y z per vertex
  std::vector<int> triangles;          // three indices per triangle
  bool normals = true;
  std::vector<std::vector<int>> seams;  // the neutral's coincident vertices
  std::vector<double> base_normals;     // the neutral's normals as stored, x y z per vertex (empty without)
  int data_fd = -1;                     // the BIN chunk's data so far, unlinked
  std::uint64_t data_size = 0;
  // Reserved layout: the data are written into the output's own temporary
  // file from `data_base` on, and finish() writes the header and JSON in
  // front of them when the JSON fits the space reserved, instead of copying
  // the data behind a JSON written last. 0: the data file is separate.
  std::uint64_t data_base = 0;
  std::string final_temp;
  // Storage::data_path given: the data file has a name and outlives a writer
  // that does not finish, for the next one to resume().
  bool persistent = false;
  std::string data_path;
  std::string asset_extras;
  bool sealed = false;
  mutable std::uint64_t seal_at = 0;  // the seal's digits in the JSON (document())
  static inline const std::string kUnsealed = std::string(16, '0');
  static std::string seal_member() {  // "keysmith_seal":"000..."; appended piece by piece (GCC 12 -Wrestrict)
    std::string member = "\"";
    member += kSealKey;
    member += "\":\"";
    member += kUnsealed;
    member += '"';
    return member;
  }
  SceneContext scene;
  bool transformed = false;  // scene.world is not the identity: positions are converted to the mesh's
  Eigen::Matrix3d to_local = Eigen::Matrix3d::Identity();  // scene.world's linear part, inverted
  Eigen::RowVector3d origin = Eigen::RowVector3d::Zero();  // scene.world's translation

  // Scene positions (#V x 3) in the mesh's own coordinates.
  Eigen::MatrixXd local(const Eigen::MatrixXd& X) const {
    if (!transformed) return X;
    return (X.rowwise() - origin) * to_local.transpose();
  }

  // JSON written so far, a few hundred bytes per shape: the members of the
  // accessors, bufferViews and targets arrays, and the names and weights.
  std::string accessors, views, targets, names, weights;
  int accessor_count = 0, view_count = 0, target_count = 0, name_count = 0, weight_count = 0;
  std::unordered_map<std::string, int> first_index;
  int shape_count = 0;
  bool finished = false;
  bool broken = false;  // a write failed: the data file is incomplete

  ~Impl() {
    if (data_fd >= 0) ::close(data_fd);
    if (!finished && !final_temp.empty() && !persistent) ::unlink(final_temp.c_str());
  }

  // The glTF JSON of the finished file: the members in the order
  // nlohmann::json sorts them, as tinygltf wrote them.
  std::string document() const {
    // mesh.extras: the target's own members and targetNames, keys sorted
    // (nlohmann::json's order); the names list is spliced in as written.
    json mesh_extras = json::object();
    if (!scene.mesh_extras.empty()) mesh_extras = json::parse(scene.mesh_extras);
    mesh_extras["targetNames"] = "\x01names";
    std::string extras_text = mesh_extras.dump();
    // tinygltf turned an empty name list into null.
    const std::string slot = "\"targetNames\":" + json("\x01names").dump();
    extras_text.replace(extras_text.find(slot), slot.size(),
                        "\"targetNames\":" + (name_count > 0 ? "[" + names + "]" : std::string("null")));
    std::string mesh = "{\"extras\":" + extras_text;
    if (!scene.mesh_name.empty()) mesh += ",\"name\":" + json(scene.mesh_name).dump();
    mesh += ",\"primitives\":[{\"attributes\":{";
    if (normals) mesh += "\"NORMAL\":2,";
    mesh += "\"POSITION\":0},\"indices\":1,\"mode\":4";
    if (target_count > 0) mesh += ",\"targets\":[" + targets + "]";
    mesh += "}]";
    if (weight_count > 0) mesh += ",\"weights\":[" + weights + "]";
    mesh += "}";
    // asset.extras: the target's, with a shard's identity beside them.
    json asset = json::object();
    if (!scene.asset_extras.empty()) asset = json::parse(scene.asset_extras);
    if (!asset_extras.empty()) asset.update(json::parse(asset_extras));
    if (sealed) asset[kSealKey] = kUnsealed;
    json node = json::object();
    if (!scene.transform_json.empty()) node = json::parse(scene.transform_json);
    node["mesh"] = 0;
    if (!scene.node_name.empty()) node["name"] = scene.node_name;
    std::string content = "{\"accessors\":[" + accessors + "],\"asset\":{";
    if (!asset.empty()) {
      const std::string extras = asset.dump();
      // Where finish() writes the seal: inside this object, whose keys no
      // name or accessor can reach.
      if (sealed)
        seal_at = content.size() + 9 + extras.find(seal_member()) + seal_member().size() - kUnsealed.size() - 1;
      content += "\"extras\":" + extras + ",";
    }
    content += "\"generator\":\"keysmith " KEYSMITH_VERSION "\",\"version\":\"2.0\"}";
    content += ",\"bufferViews\":[" + views + "],\"buffers\":[{\"byteLength\":" + std::to_string(data_size) + "}]";
    content += ",\"meshes\":[" + mesh + "],\"nodes\":[" + node.dump() + "],\"scene\":0,\"scenes\":[{\"nodes\":[0]}]}";
    return content;
  }

  void check_usable(const char* call) const {
    if (finished) throw std::logic_error(std::string("GlbWriter::") + call + " after finish()");
    if (broken) fail(path, "cannot write: an earlier write of this file failed");
  }

  // The bytes and JSON of one add, kept apart until the bytes are on disk.
  struct Staged {
    // `keep_bytes` false: only the JSON and the size (replaying a record whose
    // bytes are in the data file already).
    explicit Staged(const Impl& w, bool keep_bytes = true) : writer(w), keep(keep_bytes) {}
    const Impl& writer;
    bool keep;
    std::vector<unsigned char> bytes;
    std::uint64_t size = 0;  // bytes.size() when kept
    std::string views, accessors;
    int view_count = 0, accessor_count = 0;

    // Appends `bytes` as a new bufferView, 4-byte aligned as glTF requires
    // for float and uint32 data; `target` 0 leaves the target unset (sparse).
    int add_view(const void* data, size_t length, int target) {
      const std::uint64_t offset = aligned4(writer.data_size + size);
      if (keep) {
        bytes.resize(static_cast<size_t>(offset - writer.data_size), 0);
        const auto* p = static_cast<const unsigned char*>(data);
        bytes.insert(bytes.end(), p, p + length);
      }
      size = offset + length - writer.data_size;
      json view = json::object();
      view["buffer"] = 0;
      view["byteLength"] = static_cast<std::uint64_t>(length);
      if (offset > 0) view["byteOffset"] = offset;
      if (target != 0) view["target"] = target;
      if (writer.view_count + view_count > 0) views += ',';
      views += view.dump();
      return writer.view_count + view_count++;
    }

    int add_accessor(const json& accessor) {
      if (writer.accessor_count + accessor_count > 0) accessors += ',';
      accessors += accessor.dump();
      return writer.accessor_count + accessor_count++;
    }
  };

  // Writes a staged add's bytes (unless replayed), then keeps its JSON.
  void commit(const Staged& staged) {
    if (staged.keep)
      if (const std::string why = write_all(data_fd, staged.bytes.data(), staged.bytes.size()); !why.empty()) {
        broken = true;
        fail(path, "cannot write: " + why);
      }
    data_size += staged.size;
    views += staged.views;
    view_count += staged.view_count;
    accessors += staged.accessors;
    accessor_count += staged.accessor_count;
  }

  // One shape's views, accessor, target, name and weight; its bytes too when
  // `staged` keeps them.
  //
  // One attribute's data as add() has them, or (replaying) only their form.
  struct Part {
    const GlbWriter::Form* form;
    const float* values;           // null when replaying
    const std::uint32_t* nonzero;  // sparse, null when replaying
  };
  GlbWriter::Record stage_shape(Staged& staged, const std::string& name, const std::string& name_json,
                                const Part& position, const Part* normal);
  // Stages one attribute's views and accessor; returns the accessor.
  int stage_attribute(Staged& staged, const Part& part);
};

GlbWriter::GlbWriter(const std::string& path, const Mesh& neutral, std::uint64_t reserve_json)
    : GlbWriter(path, neutral, Storage{reserve_json, "", "", true, SceneContext{}}) {}

GlbWriter::GlbWriter(const std::string& path, const Mesh& neutral, const Storage& storage)
    : impl_(std::make_unique<Impl>()) {
  Impl& w = *impl_;
  w.path = path;
  w.asset_extras = storage.asset_extras;
  w.sealed = storage.sealed;
  w.scene = storage.scene;
  w.transformed = !w.scene.world.isIdentity(0.0);
  if (w.transformed) {
    w.to_local = w.scene.world.block<3, 3>(0, 0).inverse();
    w.origin = w.scene.world.block<3, 1>(0, 3).transpose();
  }
  remove_stale_temporaries(path);
  // The context's JSON comes on top of what json_reserve_for bounds.
  std::uint64_t reserve_json = storage.reserve_json;
  const std::uint64_t context_bytes = 2 * (w.scene.mesh_name.size() + w.scene.node_name.size()) +
                                      w.scene.mesh_extras.size() + w.scene.asset_extras.size() +
                                      w.scene.transform_json.size();
  if (reserve_json > 0 && context_bytes > 0) reserve_json += 256 + context_bytes;
  validate_neutral(neutral, path);
  w.neutral = w.local(neutral.V);
  w.normals = storage.normals;
  if (w.normals) {
    const Eigen::MatrixXd stored = w.neutral.cast<float>().cast<double>();
    w.seams = coincident_vertex_groups(stored);
    const auto n = static_cast<size_t>(stored.rows());
    w.stored_neutral.resize(3 * n);
    for (size_t i = 0; i < n; ++i)
      for (size_t c = 0; c < 3; ++c)
        w.stored_neutral[3 * i + c] = stored(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(c));
    w.triangles.resize(3 * static_cast<size_t>(neutral.F.rows()));
    for (Eigen::Index t = 0; t < neutral.F.rows(); ++t)
      for (Eigen::Index c = 0; c < 3; ++c) w.triangles[static_cast<size_t>(3 * t + c)] = neutral.F(t, c);
    w.base_normals.resize(3 * n);
    vertex_normals(w.stored_neutral.data(), n, w.triangles.data(), w.triangles.size() / 3, w.seams,
                   w.base_normals.data());
    for (size_t i = 0; i < n; ++i)
      if (w.base_normals[3 * i] == 0.0 && w.base_normals[3 * i + 1] == 0.0 && w.base_normals[3 * i + 2] == 0.0)
        for (size_t c = 0; c < 3; ++c) w.base_normals[3 * i + c] = kFallbackNormal[static_cast<Eigen::Index>(c)];
  }
  const std::vector<float> positions = to_float32(w.neutral, nullptr, path, "neutral");
  std::vector<std::uint32_t> indices(static_cast<size_t>(neutral.F.rows()) * 3);
  for (Eigen::Index f = 0; f < neutral.F.rows(); ++f)
    for (Eigen::Index c = 0; c < 3; ++c)
      indices[static_cast<size_t>(f * 3 + c)] = static_cast<std::uint32_t>(neutral.F(f, c));

  // Beside the destination, unlinked at once: the data live as long as the
  // descriptor, and nothing is left under any name if the process dies. With
  // a reservation, the output's own temporary file, which finish() renames.
  w.persistent = !storage.data_path.empty();
  const std::string data_path = w.persistent       ? storage.data_path
                                : reserve_json > 0 ? temporary_path(path)
                                                   : temporary_path(path) + ".bin";
  w.data_path = data_path;
  if (w.persistent) {
    // Kept, and taken over when it exists (resume() checks what it holds):
    // never through a symlink, and only a regular file (a FIFO would hang
    // the job, a link would send its writes elsewhere).
    w.data_fd = ::open(data_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW | O_NONBLOCK, 0666);
    struct stat st {};
    if (w.data_fd >= 0 && (::fstat(w.data_fd, &st) != 0 || !S_ISREG(st.st_mode))) {
      ::close(w.data_fd);
      w.data_fd = -1;
      fail(path, "cannot write: " + data_path + " is not a regular file");
    }
  } else {
    for (int attempt = 0; attempt < 2 && w.data_fd < 0; ++attempt) {
      w.data_fd = ::open(data_path.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
      // A stale one from a process that died with our pid: no writer uses its name.
      if (w.data_fd < 0 && errno == EEXIST && attempt == 0) ::unlink(data_path.c_str());
    }
  }
  if (w.data_fd < 0) fail(path, std::string("cannot write: ") + std::strerror(errno));
  if (reserve_json > 0) {
    w.final_temp = data_path;
    // Header (12), JSON chunk header (8), the JSON's space, BIN chunk header (8).
    w.data_base = aligned4(12 + 8 + reserve_json + 8);
    if (::lseek(w.data_fd, static_cast<off_t>(w.data_base), SEEK_SET) < 0)
      fail(path, std::string("cannot write: ") + std::strerror(errno));
  } else if (!w.persistent && ::unlink(data_path.c_str()) != 0) {
    fail(path, std::string("cannot write: ") + std::strerror(errno));
  }

  Impl::Staged staged(w);
  json position = vec3_accessor(positions.data(), positions.size() / 3, false, positions.size() / 3);
  position["bufferView"] =
      staged.add_view(positions.data(), positions.size() * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER);
  staged.add_accessor(position);
  json index = json::object();
  index["bufferView"] =
      staged.add_view(indices.data(), indices.size() * sizeof(std::uint32_t), TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
  index["componentType"] = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
  index["count"] = static_cast<std::uint64_t>(indices.size());
  index["type"] = "SCALAR";
  staged.add_accessor(index);
  if (w.normals) {
    const std::vector<float> normals(w.base_normals.begin(), w.base_normals.end());
    json normal = vec3_accessor(normals.size() / 3);
    normal["bufferView"] =
        staged.add_view(normals.data(), normals.size() * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER);
    staged.add_accessor(normal);
  }
  w.commit(staged);
}

GlbWriter::~GlbWriter() = default;

std::uint64_t GlbWriter::json_reserve_for(std::int64_t vertex_count, const std::vector<std::string>& names) {
  const auto shapes = static_cast<std::uint64_t>(names.size());
  if (vertex_count <= 0 || shapes * static_cast<std::uint64_t>(vertex_count) * 12 < (64ull << 20)) return 0;
  size_t longest = 0;
  for (const std::string& name : names) longest = std::max(longest, name.size());
  // Per shape at most: a sparse POSITION accessor with six floats of up to 25
  // characters and its three buffer views with 20-digit offsets (under 800),
  // a sparse NORMAL accessor and its views (under 600), the target, the
  // weight, and the name with every byte escaped (\u00XX). The fixed part
  // (asset, mesh, node, scene, the neutral's three accessors and views) is
  // under 2 KiB.
  return 4096 + shapes * (1664 + 6 * static_cast<std::uint64_t>(longest) + 2);
}

bool GlbWriter::normals_fit(std::int64_t vertex_count, std::int64_t triangle_count, std::uint64_t shapes,
                            size_t longest_name) {
  const auto v = static_cast<std::uint64_t>(std::max<std::int64_t>(vertex_count, 0));
  const auto t = static_cast<std::uint64_t>(std::max<std::int64_t>(triangle_count, 0));
  const std::uint64_t json = 4096 + shapes * (1664 + 6 * static_cast<std::uint64_t>(longest_name) + 2);
  const std::uint64_t data = v * 24 + t * 12 + shapes * v * 24;
  return 12 + 8 + json + 8 + data <= std::numeric_limits<std::uint32_t>::max();
}

int GlbWriter::shape_count() const { return impl_->shape_count; }

bool GlbWriter::writes_normals() const { return impl_->normals; }

GlbWriter::Prepared GlbWriter::prepare(const std::string& name, const Eigen::MatrixXd& positions, int index) const {
  const Impl& w = *impl_;
  const int k = index >= 0 ? index : w.shape_count;
  const Eigen::Index vertex_count = w.neutral.rows();

  // Everything that can be wrong with the shape is found before a byte is
  // written, so that the writer stays usable after such an error.
  if (name.empty()) fail(w.path, "shape " + std::to_string(k) + " has an empty name");
  validate_shape(positions, vertex_count, k, name, w.path);
  const std::string what = "shape " + std::to_string(k) + " '" + name + "'";
  if (w.transformed) return prepare_delta(name, to_float32(w.local(positions), &w.neutral, w.path, what), k);
  return prepare_delta(name, to_float32(positions, &w.neutral, w.path, what), k);
}

GlbWriter::Prepared GlbWriter::prepare_delta(const std::string& name, std::vector<float> delta_values,
                                             int index) const {
  const Impl& w = *impl_;
  const int k = index >= 0 ? index : w.shape_count;
  const Eigen::Index vertex_count = w.neutral.rows();
  if (name.empty()) fail(w.path, "shape " + std::to_string(k) + " has an empty name");
  if (delta_values.size() != static_cast<size_t>(vertex_count) * 3)
    fail(w.path, "shape " + std::to_string(k) + " '" + name + "' has " + std::to_string(delta_values.size() / 3) +
                     " vertices, the neutral has " + std::to_string(vertex_count));
  for (const float v : delta_values)
    if (!std::isfinite(v)) fail(w.path, "cannot write: shape " + std::to_string(k) + " '" + name + "' is not finite");
  Prepared p;
  p.name = name;
  try {
    p.name_json = json(name).dump();
  } catch (const std::exception& e) {
    // nlohmann::json refuses a name that is not valid UTF-8.
    fail(w.path, "cannot write: " + one_line(e.what()));
  }
  const auto n = static_cast<size_t>(vertex_count);
  if (w.normals) {
    // The normals of what the file stores: the neutral plus the float32
    // delta, in buffers each thread keeps (fresh ones page-fault per shape).
    thread_local std::vector<double> positions, normals;
    positions.resize(3 * n);
    normals.resize(3 * n);
    for (size_t i = 0; i < 3 * n; ++i) positions[i] = w.stored_neutral[i] + static_cast<double>(delta_values[i]);
    vertex_normals(positions.data(), n, w.triangles.data(), w.triangles.size() / 3, w.seams, normals.data());
    std::vector<float> normal_delta(n * 3, 0.0f);
    for (size_t i = 0; i < n; ++i) {
      const double* r = &normals[3 * i];
      // A vertex whose triangles collapse in this shape keeps the neutral's normal.
      if (r[0] == 0.0 && r[1] == 0.0 && r[2] == 0.0) continue;
      for (size_t c = 0; c < 3; ++c) normal_delta[3 * i + c] = static_cast<float>(r[c] - w.base_normals[3 * i + c]);
    }
    p.normal = stored_form(std::move(normal_delta), n, false);
    p.has_normal = true;
  }
  p.position = stored_form(std::move(delta_values), n, true);
  return p;
}

int GlbWriter::Impl::stage_attribute(Staged& staged, const Part& part) {
  const GlbWriter::Form& form = *part.form;
  const auto n = static_cast<size_t>(neutral.rows());
  const size_t values = (form.dense ? n : form.listed) * 3;
  json a = json::parse(form.accessor);
  if (form.dense) {
    a["bufferView"] = staged.add_view(part.values, values * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER);
    return staged.add_accessor(a);
  }
  const size_t listed = form.listed;
  json indices = json::object();
  if (n < 65536) {
    std::vector<std::uint16_t> idx;
    if (staged.keep) idx.assign(part.nonzero, part.nonzero + listed);
    indices["bufferView"] = staged.add_view(idx.data(), listed * 2, 0);
    indices["componentType"] = TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
  } else {
    indices["bufferView"] = staged.add_view(part.nonzero, listed * 4, 0);
    indices["componentType"] = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
  }
  indices["byteOffset"] = 0;
  json values_ref = json::object();
  values_ref["bufferView"] = staged.add_view(part.values, values * sizeof(float), 0);
  values_ref["byteOffset"] = 0;
  a["sparse"] = {{"count", static_cast<int>(listed)}, {"indices", indices}, {"values", values_ref}};
  return staged.add_accessor(a);
}

GlbWriter::Record GlbWriter::Impl::stage_shape(Staged& staged, const std::string& name, const std::string& name_json,
                                               const Part& position, const Part* normal) {
  const int k = shape_count;
  if (const auto it = first_index.find(name); it != first_index.end())
    fail(path, "duplicate target name '" + name + "' (shapes " + std::to_string(it->second) + " and " +
                   std::to_string(k) + ")");
  const int position_accessor = stage_attribute(staged, position);
  const int normal_accessor = normal ? stage_attribute(staged, *normal) : -1;
  Record r;
  r.name = name;
  r.position = *position.form;
  r.has_normal = normal != nullptr;
  if (normal) r.normal = *normal->form;
  r.bytes = staged.size;
  if (staged.keep) r.hash = hash_bytes(staged.bytes.data(), staged.bytes.size());
  commit(staged);

  // Keys sorted, as nlohmann::json writes them.
  std::string target = "{";
  if (normal) target += "\"NORMAL\":" + std::to_string(normal_accessor) + ",";
  target += "\"POSITION\":" + std::to_string(position_accessor) + "}";
  append_item(targets, target_count, target);
  append_item(names, name_count, name_json);
  append_item(weights, weight_count, json(0.0).dump());
  first_index.emplace(name, k);
  ++shape_count;
  return r;
}

namespace {
GlbWriter::Form form_of(const GlbWriter::Attribute& a) {
  return GlbWriter::Form{a.dense, static_cast<std::uint32_t>(a.dense ? 0 : a.nonzero.size()), a.accessor};
}
}  // namespace

GlbWriter::Record GlbWriter::add(Prepared&& p) {
  Impl& w = *impl_;
  w.check_usable("add");
  if (p.has_normal != w.normals)
    throw std::logic_error("GlbWriter::add: a shape prepared with normals other than the writer's");
  Impl::Staged staged(w);
  const Form position_form = form_of(p.position), normal_form = form_of(p.normal);
  const Impl::Part position{&position_form, p.position.values.data(), p.position.nonzero.data()};
  const Impl::Part normal{&normal_form, p.normal.values.data(), p.normal.nonzero.data()};
  return w.stage_shape(staged, p.name, p.name_json, position, p.has_normal ? &normal : nullptr);
}

namespace {

// One attribute of a resumed record, read back from its bytes (`data`, which
// start at the writer's data offset `base`; `size` is how far the views
// reach so far): the views where stage_attribute puts them, the data decoded
// (sparse indices strictly increasing and in range, every value finite) and
// encoded again by stored_form, which must give the record's form exactly:
// the same rules a fresh shape is written by. False at the first mismatch.
bool attribute_is_well_formed(const GlbWriter::Form& form, size_t n, bool bounds, const std::vector<unsigned char>& data,
                              std::uint64_t base, std::uint64_t& size) {
  const auto view = [&](std::uint64_t length) -> const unsigned char* {
    const std::uint64_t offset = aligned4(base + size) - base;
    if (offset + length > data.size()) return nullptr;
    size = offset + length;
    return data.data() + offset;
  };
  std::vector<float> delta(3 * n, 0.0f);
  std::vector<std::uint32_t> listed;
  if (form.dense) {
    if (form.listed != 0) return false;
    const unsigned char* values = view(3 * n * sizeof(float));
    if (!values) return false;
    std::memcpy(delta.data(), values, 3 * n * sizeof(float));
  } else {
    if (form.listed < 1 || form.listed > n) return false;
    const size_t index_size = n < 65536 ? 2 : 4;
    const unsigned char* indices = view(form.listed * index_size);
    const unsigned char* values = indices ? view(form.listed * 3 * sizeof(float)) : nullptr;
    if (!values) return false;
    for (size_t k = 0; k < form.listed; ++k) {
      std::uint32_t i = 0;
      if (index_size == 2) {
        std::uint16_t i16 = 0;
        std::memcpy(&i16, indices + 2 * k, 2);
        i = i16;
      } else {
        std::memcpy(&i, indices + 4 * k, 4);
      }
      if (i >= n || (!listed.empty() && i <= listed.back())) return false;
      listed.push_back(i);
      std::memcpy(&delta[3 * i], values + 12 * k, 12);
    }
  }
  for (const float v : delta)
    if (!std::isfinite(v)) return false;
  const GlbWriter::Attribute again = stored_form(std::move(delta), n, bounds);
  return again.dense == form.dense && again.accessor == form.accessor && (form.dense || again.nonzero == listed);
}

}  // namespace

size_t GlbWriter::resume(const std::vector<Record>& done) {
  Impl& w = *impl_;
  w.check_usable("resume");
  if (!w.persistent) throw std::logic_error("GlbWriter::resume without Storage::data_path");
  if (w.shape_count > 0) throw std::logic_error("GlbWriter::resume after add");
  struct stat data_file {};
  if (::fstat(w.data_fd, &data_file) != 0) fail(w.path, std::string("cannot write: ") + std::strerror(errno));
  const auto n = static_cast<size_t>(w.neutral.rows());
  size_t taken = 0;
  std::vector<unsigned char> bytes;
  for (const Record& r : done) {
    // The record's bytes where this writer would put them, hashed; a size
    // beyond what the data file holds is checked before any allocation.
    const auto at = static_cast<off_t>(w.data_base + w.data_size);
    if (r.bytes > static_cast<std::uint64_t>(std::max<off_t>(0, data_file.st_size - at))) break;
    bytes.resize(static_cast<size_t>(r.bytes));
    if (::pread(w.data_fd, bytes.data(), bytes.size(), at) != static_cast<ssize_t>(bytes.size()) ||
        hash_bytes(bytes.data(), bytes.size()) != r.hash)
      break;
    if (r.has_normal != w.normals) break;
    // Verified, not trusted: the forms must be what writing these bytes
    // afresh gives, and the bytes must end where the record says.
    std::uint64_t reach = 0;
    if (!attribute_is_well_formed(r.position, n, true, bytes, w.data_size, reach) ||
        (r.has_normal && !attribute_is_well_formed(r.normal, n, false, bytes, w.data_size, reach)) ||
        reach != r.bytes)
      break;
    Impl::Staged staged(w, false);
    std::string name_json;
    try {
      name_json = json(r.name).dump();
    } catch (const std::exception&) {
      break;
    }
    if (w.first_index.count(r.name)) break;
    const Impl::Part position{&r.position, nullptr, nullptr}, normal{&r.normal, nullptr, nullptr};
    w.stage_shape(staged, r.name, name_json, position, r.has_normal ? &normal : nullptr);
    if (staged.size != r.bytes) throw std::logic_error("GlbWriter::resume: a verified record's size changed");
    ++taken;
  }
  const auto end = static_cast<off_t>(w.data_base + w.data_size);
  if (::ftruncate(w.data_fd, end) != 0 || ::lseek(w.data_fd, end, SEEK_SET) < 0) {
    w.broken = true;
    fail(w.path, std::string("cannot write: ") + std::strerror(errno));
  }
  return taken;
}

void GlbWriter::finish() {
  Impl& w = *impl_;
  w.check_usable("finish");

  std::string content = w.document();

  // GLB: 12-byte header, the JSON chunk padded with spaces, the BIN chunk
  // padded with zeros, every chunk 4-byte aligned.
  const std::uint64_t json_padding = aligned4(content.size()) - content.size();
  const std::uint64_t data_padding = aligned4(w.data_size) - w.data_size;
  const std::uint64_t length =
      12 + 8 + content.size() + json_padding + (w.data_size > 0 ? 8 + w.data_size + data_padding : 0);
  if (length > std::numeric_limits<std::uint32_t>::max())
    fail(w.path, "cannot write: the GLB would have " + std::to_string(length) +
                     " bytes, more than the 4 GiB its 32-bit header can describe");
  std::vector<unsigned char> head;
  const auto put_u32 = [&](std::uint64_t v) {
    const auto u = static_cast<std::uint32_t>(v);
    const auto* p = reinterpret_cast<const unsigned char*>(&u);
    head.insert(head.end(), p, p + 4);
  };
  head.insert(head.end(), {'g', 'l', 'T', 'F'});
  put_u32(2);
  put_u32(length);
  put_u32(content.size() + json_padding);
  put_u32(0x4E4F534A);  // "JSON"
  const size_t content_size = content.size();
  head.insert(head.end(), content.begin(), content.end());
  head.insert(head.end(), static_cast<size_t>(json_padding), ' ');
  if (w.data_size > 0) {
    put_u32(w.data_size + data_padding);
    put_u32(0x004E4942);  // "BIN\0"
  }
  std::string().swap(content);

  if (w.data_base > 0 && 20 + content_size <= w.data_base - 8) {
    // The JSON fits the reserved space: spaces fill the rest of its chunk
    // (JSON allows them), the BIN chunk's header goes right before the data.
    std::vector<unsigned char> front(static_cast<size_t>(w.data_base), ' ');
    const std::uint64_t json_chunk = w.data_base - 8 - 20;
    std::memcpy(front.data(), head.data(), 20 + content_size);
    const auto put_at = [&](size_t at, std::uint64_t v) {
      const auto u = static_cast<std::uint32_t>(v);
      std::memcpy(front.data() + at, &u, 4);
    };
    const std::uint64_t reserved_length = w.data_base + w.data_size + data_padding;
    if (reserved_length > std::numeric_limits<std::uint32_t>::max())
      fail(w.path, "cannot write: the GLB would have " + std::to_string(reserved_length) +
                       " bytes, more than the 4 GiB its 32-bit header can describe");
    put_at(8, reserved_length);
    put_at(12, json_chunk);
    put_at(static_cast<size_t>(w.data_base - 8), w.data_size + data_padding);
    put_at(static_cast<size_t>(w.data_base - 4), 0x004E4942);  // "BIN\0"
    std::string why;
    if (data_padding > 0) {
      const unsigned char zeros[4] = {0, 0, 0, 0};
      why = write_all(w.data_fd, zeros, static_cast<size_t>(data_padding));
    }
    if (why.empty() && ::pwrite(w.data_fd, front.data(), front.size(), 0) != static_cast<ssize_t>(front.size()))
      why = std::strerror(errno);
    if (why.empty() && w.sealed) why = seal_file(w.data_fd, reserved_length, 20 + w.seal_at);
    if (::close(w.data_fd) != 0 && why.empty()) why = std::strerror(errno);
    w.data_fd = -1;
    if (why.empty() && std::rename(w.final_temp.c_str(), w.path.c_str()) != 0) why = std::strerror(errno);
    if (!why.empty()) {
      if (!w.persistent) ::unlink(w.final_temp.c_str());
      w.broken = true;
      fail(w.path, "cannot write: " + why);
    }
    w.finished = true;
    return;
  }

  const std::string temp = w.data_base > 0 ? temporary_path(w.path) + ".json" : temporary_path(w.path);
  const int fd = ::open(temp.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd < 0) {
    w.broken = true;
    fail(w.path, std::string("cannot write: ") + std::strerror(errno));
  }
  std::string why = write_all(fd, head.data(), head.size());
  if (why.empty()) why = copy_all(w.data_fd, fd, w.data_size, static_cast<off_t>(w.data_base));
  if (why.empty() && data_padding > 0) {
    const unsigned char zeros[4] = {0, 0, 0, 0};
    why = write_all(fd, zeros, static_cast<size_t>(data_padding));
  }
  if (why.empty() && w.sealed) why = seal_file(fd, length, 20 + w.seal_at);
  if (::close(fd) != 0 && why.empty()) why = std::strerror(errno);
  if (why.empty() && std::rename(temp.c_str(), w.path.c_str()) != 0) why = std::strerror(errno);
  if (!why.empty()) {
    ::unlink(temp.c_str());
    w.broken = true;
    fail(w.path, "cannot write: " + why);
  }
  ::close(w.data_fd);
  w.data_fd = -1;
  // The JSON did not fit, or nothing was reserved: the data were copied.
  if (!w.final_temp.empty() || w.persistent) ::unlink(w.data_path.c_str());
  w.finished = true;
}

bool check_seal(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) fail(path, std::string("cannot read: ") + std::strerror(errno));
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) fail(path, "not a regular file");
  const auto length = static_cast<std::uint64_t>(st.st_size);
  // The JSON chunk, where the seal is: after the 12-byte header and its own 8.
  unsigned char head[20];
  if (length < 20 || ::pread(fd, head, 20, 0) != 20) fail(path, "too short for a GLB");
  std::uint32_t json_length = 0;
  std::memcpy(&json_length, head + 12, 4);
  if (json_length > length - 20) fail(path, "its JSON chunk runs past the end of the file");
  std::string text(json_length, '\0');
  if (::pread(fd, text.data(), text.size(), 20) != static_cast<ssize_t>(text.size()))
    fail(path, std::string("cannot read: ") + std::strerror(errno));
  // The seal is asset.extras.keysmith_seal; its digits are found as written,
  // in the asset object (which keysmith writes right after the accessors,
  // whose JSON holds no strings).
  std::string digits;
  try {
    const json doc = json::parse(text);
    const auto extras = doc.at("asset").find("extras");
    if (extras == doc.at("asset").end() || !extras->is_object() || !extras->contains(kSealKey)) return false;
    digits = extras->at(kSealKey).get<std::string>();
  } catch (const std::exception&) {
    fail(path, "its JSON does not parse, or its seal is not a string");
  }
  if (digits.size() != 16 || digits.find_first_not_of("0123456789abcdef") != std::string::npos)
    fail(path, "its seal is malformed");
  const std::string member = "\"" + std::string(kSealKey) + "\":\"" + digits + "\"";
  const size_t asset_at = text.find("\"asset\":{");
  const size_t found = asset_at == std::string::npos ? std::string::npos : text.find(member, asset_at);
  if (found == std::string::npos) fail(path, "its seal is malformed");
  const size_t digits_at = found + member.size() - 17;
  // The hash of the file with zeros for the digits, as seal_file took it.
  std::string why;
  const std::uint64_t hash = hash_with_zeroed_digits(fd, length, 20 + digits_at, 20 + digits_at + 16, why);
  if (!why.empty()) fail(path, "cannot read: " + why);
  if (hex64(hash) != digits) fail(path, "it changed after keysmith wrote it (its seal does not match)");
  return true;
}

}  // namespace keysmith
