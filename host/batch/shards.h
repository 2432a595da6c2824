// Shards: a job's shapes cut into N contiguous parts, so that any farm
// scheduler that hands out an index (a Slurm job array, a Kubernetes indexed
// job, a render-farm task number) can spread one job over machines. Shard I
// of N writes its part of the output as a GLB of its own, stamped with the
// run it belongs to; merge_shards joins the parts into the file the unsharded
// run writes, byte for byte.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace keysmith {

struct Shard {
  int index = 1;  // 1 <= index <= count
  int count = 1;
  bool whole() const { return count == 1; }
};

// "I/N". Throws std::invalid_argument "--shard must be I/N with 1 <= I <= N (got '0/3')".
Shard parse_shard(const std::string& text);

// Shard I of N over `total` shapes: [floor((I-1) total / N), floor(I total / N)).
struct ShapeRange {
  size_t begin = 0, end = 0;
};
ShapeRange shard_range(const Shard& shard, size_t total);

// A part's identity, written as asset.extras.keysmith_shard: the run (the
// fingerprint of everything but the shard), which shard, and what the merged
// file needs to come out as the unsharded one (its shape count and JSON
// reservation, GlbWriter::json_reserve_for).
struct ShardStamp {
  std::string run;
  Shard shard;
  size_t total = 0;
  std::uint64_t reserve_json = 0;
  bool normals = false;  // the run writes normals (GlbWriter::Storage::normals)
};
std::string shard_extras(const ShardStamp& stamp);  // the asset.extras object, JSON text
std::optional<ShardStamp> read_shard_stamp(const std::string& asset_extras);

// Joins the parts (in any order) into `out`, atomically. Throws InputError
// naming the part that is not a shard, changed after its shard wrote it (its
// seal, glb_writer.h), belongs to another run, repeats a shard or differs in
// its neutral, or naming the missing shard ("<out>: shard 3/4 is missing").
void merge_shards(const std::string& out, const std::vector<std::string>& parts);

}  // namespace keysmith
