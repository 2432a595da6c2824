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
// sparse where that is smaller), names in mesh.extras.targetNames, and passes
// the Khronos glTF validator; write_glb is the one-call form, and the bytes
// are those write_glb has always written (tinygltf's serialisation).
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
  };
  GlbWriter(const std::string& path, const Mesh& neutral, const Storage& storage);

  // The reservation to give for up to `names.size()` shapes of a mesh of
  // `vertex_count` vertices: a bound on their JSON (every shape's entries at
  // their longest), or 0 when the data would be under 64 MiB, where the copy
  // costs little and the JSON's padding would be a larger share of the file.
  static std::uint64_t json_reserve_for(std::int64_t vertex_count, const std::vector<std::string>& names);
  ~GlbWriter();
  GlbWriter(const GlbWriter&) = delete;
  GlbWriter& operator=(const GlbWriter&) = delete;

  // What add(Prepared) wrote for one shape, enough to add it again without
  // its data: the name, the form, and the bytes it took (with their hash,
  // which resume() checks against the data file).
  struct Record {
    std::string name;
    bool dense = true;
    std::uint32_t listed = 0;  // sparse: the vertices listed
    std::string accessor;      // Prepared::accessor
    std::uint64_t bytes = 0;   // data bytes, alignment included
    std::uint64_t hash = 0;    // of those bytes (host/core/hash.h)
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

  // add() in two halves, so that shapes can be converted on many threads and
  // appended in order: prepare() checks the shape and makes its float32 delta
  // and the dense-or-sparse choice, touching nothing of the writer (safe from
  // several threads at once, given `index`, the shape's position, which
  // messages name; -1 reads it from the writer); add(Prepared) appends it
  // (refusing a name given twice) and returns its Record.
  struct Prepared {
    std::string name, name_json;
    std::vector<float> delta;            // #V x 3 dense, or the listed vertices' values
    std::vector<std::uint32_t> nonzero;  // the vertices the sparse form lists; empty when dense
    bool dense = true;
    std::string accessor;  // the accessor's JSON, without its buffer views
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

}  // namespace keysmith
