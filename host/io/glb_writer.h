// Writes a GLB while its shapes are still being made: the binary part is
// streamed to a temporary file beside the destination as shapes arrive, and
// finish() writes the JSON (which a GLB stores first) and renames the complete
// file into place. A writer destroyed before finish(), or a failure at any
// step, leaves nothing under the destination's name (an existing file there is
// left as it was) and removes its temporaries. Memory does not grow with the
// number of shapes beyond a few hundred bytes of JSON each; the binary data
// are never held beyond the shape being added.
//
// The file holds the neutral and one morph target per shape (POSITION deltas,
// and the NORMAL deltas of smooth vertex normals, each sparse where that is
// smaller), names in mesh.extras.targetNames, and passes the Khronos glTF
// validator; write_glb is the one-call form. The JSON is spelled as
// tinygltf's serialisation spells it (sorted keys, its number format).
//
// Normals: area-weighted smooth vertex normals of the neutral and of each
// shape, seam copies joined as the renderer joins them (vertex_normals with
// Seams::shared, host/core/mesh_ops.h; the seams are the neutral's), so the
// file opens smooth-shaded, lighting follows the expressions (morph normals),
// and a tool that exports it again with its defaults keeps one vertex per
// vertex instead of splitting every corner of a flat-shaded mesh. A shape's
// normals are those of the positions the file stores (neutral + float32
// delta), so a shape written from a GLB's own deltas (prepare_delta) gets the
// same bytes. A vertex of no triangle gets +Z (glTF wants unit normals).
//
// Temporaries: the data go to "<path>.tmp-<pid>.bin", unlinked as soon as it
// is opened (so not even a crash leaves it behind); finish() writes
// "<path>.tmp-<pid>" (host/core/atomic_file.h) and renames it over `path`.
// One writer per destination and process at a time. A GLB cannot exceed
// 4 GiB (its header is 32-bit): a 26,719-vertex head holds about 13,000
// dense shapes.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "host/core/mesh.h"
#include "host/io/scene_context.h"

namespace keysmith {

class GlbWriter {
 public:
  // Starts `path` with `neutral` (#V x 3 positions, #F x 3 triangles). Throws
  // InputError "<path>: cannot write: <reason>" when the temporary file cannot
  // be created or a coordinate does not fit in float32, and InputError with
  // validate_neutral's message when the neutral is not a valid mesh.
  //
  // `reserve_json` > 0 writes the data into the output's own temporary file
  // after that many bytes kept for the JSON, which finish() then writes in
  // front of them (padded with spaces) instead of copying the data behind it:
  // for a large output (10,000 heads: 3 GB) that saves the copy. A reservation
  // too small falls back to the copy. Until finish(), a process killed then
  // leaves that temporary file behind.
  GlbWriter(const std::string& path, const Mesh& neutral, std::uint64_t reserve_json = 0);

  // Where and how the data are kept, for jobs that can be resumed or merged.
  struct Storage {
    std::uint64_t reserve_json = 0;  // as above
    // Non-empty: the data go to this named file (created, or taken over with
    // resume()), which stays until finish() has put the output in place; a
    // killed process leaves it for the next one. Empty: a temporary file.
    std::string data_path;
    // Non-empty: a JSON object written as asset.extras (a shard's identity).
    std::string asset_extras;
    // false: no NORMAL attribute and no normal deltas (a file about half as
    // large, shaded flat by most viewers).
    bool normals = true;
    // The target's names, extras and node transform, written back
    // (scene_context.h): the node and mesh names, mesh.extras beside
    // targetNames, asset.extras (beside asset_extras' members), the node's
    // transform. Positions given to the constructor and to prepare() are in
    // scene coordinates and stored as scene.world^-1 of them; prepare_delta's
    // deltas are stored as given.
    SceneContext scene;
    // true: the file carries a seal (kSealKey in asset.extras, checked by
    // check_seal), so that a reader can tell it is the very file keysmith
    // wrote: a shard's part, which merge takes apart again.
    bool sealed = false;
  };
  GlbWriter(const std::string& path, const Mesh& neutral, const Storage& storage);

  // The reservation to give for up to `names.size()` shapes of a mesh of
  // `vertex_count` vertices: a bound on their JSON (every shape's entries at
  // their longest), or 0 when the data would be under 64 MiB, where the copy
  // costs little and the JSON's padding would be a larger share of the file.
  static std::uint64_t json_reserve_for(std::int64_t vertex_count, const std::vector<std::string>& names);

  // Whether `shapes` shapes of a mesh of `vertex_count` vertices and
  // `triangle_count` triangles fit a GLB (4 GiB) with their normals when every
  // shape moves every vertex (dense POSITION and NORMAL deltas) and its JSON
  // takes what json_reserve_for allows for names of `longest_name` bytes. A
  // job decides from this, before its first shape, whether to write normals:
  // 10,000 full heads of 26,719 vertices fit without normals, not with them.
  static bool normals_fit(std::int64_t vertex_count, std::int64_t triangle_count, std::uint64_t shapes,
                          size_t longest_name);
  ~GlbWriter();
  GlbWriter(const GlbWriter&) = delete;
  GlbWriter& operator=(const GlbWriter&) = delete;

  // The form one morph attribute (POSITION or NORMAL delta) was stored in.
  struct Form {
    bool dense = true;
    std::uint32_t listed = 0;  // sparse: the vertices listed
    std::string accessor;      // the accessor's JSON, without its buffer views
  };

  // What add(Prepared) wrote for one shape, enough to add it again without
  // its data: the name, the forms, and the bytes it took (with their hash,
  // which resume() checks against the data file).
  struct Record {
    std::string name;
    Form position;
    bool has_normal = false;
    Form normal;              // when has_normal
    std::uint64_t bytes = 0;  // data bytes, alignment included
    std::uint64_t hash = 0;   // of those bytes (host/core/hash.h)
  };

  // Appends one morph target: `positions` (#V x 3) absolute, in the neutral's
  // vertex order. Throws InputError naming the file and the shape when a value
  // does not fit in float32 ("<path>: cannot write: shape 3 'smile' vertex 7
  // does not fit in float32") or is not finite, when the name is empty, not
  // UTF-8 or already used, or the vertex count differs (validate_blendshape_set's
  // messages); the writer is unchanged by those and can go on. When the disk
  // refuses the data ("<path>: cannot write: <reason>") the writer is spent:
  // every later call throws. std::logic_error after finish().
  Record add(const std::string& name, const Eigen::MatrixXd& positions) { return add(prepare(name, positions)); }
  int shape_count() const;
  bool writes_normals() const;  // Storage::normals

  // add() in two halves, so that shapes can be converted on many threads and
  // appended in order: prepare() checks the shape and makes its float32 delta
  // and the dense-or-sparse choice, touching nothing of the writer (safe from
  // several threads at once, given `index`, the shape's position, which
  // messages name; -1 reads it from the writer); add(Prepared) appends it
  // (refusing a name given twice) and returns its Record.
  struct Attribute {
    std::vector<float> values;           // #V x 3 dense, or the listed vertices' values
    std::vector<std::uint32_t> nonzero;  // the vertices the sparse form lists; empty when dense
    bool dense = true;
    std::string accessor;  // the accessor's JSON, without its buffer views
  };
  struct Prepared {
    std::string name, name_json;
    Attribute position;
    bool has_normal = false;
    Attribute normal;  // when has_normal
  };
  Prepared prepare(const std::string& name, const Eigen::MatrixXd& positions, int index = -1) const;
  Record add(Prepared&& shape);

  // A writer with storage.data_path continued where an earlier one (killed,
  // say) stopped: `done` are that writer's records in order; each one's bytes
  // are checked in the data file, and the first one missing or different
  // ends the list there. Returns how many records were taken; anything after
  // them in the data file is cut off. On a fresh data file it takes none.
  size_t resume(const std::vector<Record>& done);

  // prepare() from a float32 delta as a GLB stores it (#V x 3, the values
  // read back from a file this writer made): the same Prepared, so the same
  // bytes, as the positions it was made from (merging shards).
  Prepared prepare_delta(const std::string& name, std::vector<float> delta, int index = -1) const;

  // Writes the JSON, then renames the complete file over `path`. Throws
  // InputError "<path>: cannot write: <reason>" (nothing left behind, the
  // writer spent); std::logic_error when called twice.
  void finish();

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// A sealed GLB's asset.extras member: 16 hex digits of the hash (hash.h) of
// the whole file as written with those digits as zeros. Any change to the file
// after keysmith wrote it, one flipped bit anywhere, breaks the seal.
inline constexpr const char* kSealKey = "keysmith_seal";

// Whether the GLB at `path` is the file keysmith sealed: true when its seal
// matches, false when it has none. Throws InputError "<path>: ..." when the
// file cannot be read or its seal does not match ("changed after keysmith
// wrote it"). Reads the file once, in blocks (no copy of it in memory).
bool check_seal(const std::string& path);

}  // namespace keysmith
