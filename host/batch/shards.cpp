#include "host/batch/shards.h"

#include <algorithm>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "host/core/errors.h"
#include "host/io/glb_writer.h"
#include "host/io/stored_glb.h"

namespace keysmith {

Shard parse_shard(const std::string& text) {
  const std::string why = "--shard must be I/N with 1 <= I <= N (got '" + text + "')";
  const size_t slash = text.find('/');
  if (slash == std::string::npos) throw std::invalid_argument(why);
  const auto number = [&](const std::string& digits) {
    if (digits.empty() || digits.size() > 6 || digits.find_first_not_of("0123456789") != std::string::npos)
      throw std::invalid_argument(why);
    return std::stoi(digits);
  };
  Shard s{number(text.substr(0, slash)), number(text.substr(slash + 1))};
  if (s.index < 1 || s.index > s.count) throw std::invalid_argument(why);
  return s;
}

ShapeRange shard_range(const Shard& shard, size_t total) {
  const auto at = [&](int i) { return static_cast<size_t>(static_cast<unsigned long long>(total) * i / shard.count); };
  return {at(shard.index - 1), at(shard.index)};
}

std::string shard_extras(const ShardStamp& stamp) {
  nlohmann::json j;
  j["keysmith_shard"] = {{"run", stamp.run},     {"index", stamp.shard.index},         {"count", stamp.shard.count},
                         {"total", stamp.total}, {"reserve_json", stamp.reserve_json}, {"normals", stamp.normals}};
  return j.dump();
}

std::optional<ShardStamp> read_shard_stamp(const std::string& asset_extras) {
  if (asset_extras.empty()) return std::nullopt;
  try {
    const nlohmann::json j = nlohmann::json::parse(asset_extras).at("keysmith_shard");
    ShardStamp s;
    s.run = j.at("run").get<std::string>();
    s.shard.index = j.at("index").get<int>();
    s.shard.count = j.at("count").get<int>();
    s.total = j.at("total").get<size_t>();
    s.reserve_json = j.at("reserve_json").get<std::uint64_t>();
    s.normals = j.value("normals", false);  // parts written before normals had none
    if (s.shard.index < 1 || s.shard.index > s.shard.count) return std::nullopt;
    return s;
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

void merge_shards(const std::string& out, const std::vector<std::string>& parts) {
  if (parts.empty()) throw InputError(out + ": no parts to merge");
  struct Part {
    std::unique_ptr<StoredGlb> file;
    ShardStamp stamp;
  };
  std::vector<Part> list;
  for (const std::string& path : parts) {
    // The very file its shard wrote: one changed bit would change the merge.
    if (!check_seal(path)) throw InputError(path + ": not a shard of a keysmith run (it carries no seal)");
    Part p{std::make_unique<StoredGlb>(path), {}};
    const auto stamp = read_shard_stamp(p.file->asset_extras());
    if (!stamp) throw InputError(path + ": not a shard of a keysmith run (written without --shard)");
    p.stamp = *stamp;
    if (!list.empty()) {
      const Part& first = list.front();
      if (p.stamp.run != first.stamp.run || p.stamp.shard.count != first.stamp.shard.count)
        throw InputError(path + ": shard " + std::to_string(p.stamp.shard.index) + "/" +
                         std::to_string(p.stamp.shard.count) + " of another run than " + first.file->path() +
                         " (its inputs or options differ)");
      for (const Part& q : list)
        if (q.stamp.shard.index == p.stamp.shard.index)
          throw InputError(path + ": shard " + std::to_string(p.stamp.shard.index) + "/" +
                           std::to_string(p.stamp.shard.count) + " is given twice (also " + q.file->path() + ")");
      const Mesh& a = first.file->neutral();
      const Mesh& b = p.file->neutral();
      if (a.V.rows() != b.V.rows() || a.F.rows() != b.F.rows() || a.V != b.V || a.F != b.F)
        throw InputError(path + ": its neutral differs from " + first.file->path() + "'s");
    }
    list.push_back(std::move(p));
  }
  const int count = list.front().stamp.shard.count;
  std::sort(list.begin(), list.end(),
            [](const Part& a, const Part& b) { return a.stamp.shard.index < b.stamp.shard.index; });
  for (int i = 1; i <= count; ++i)
    if (i > static_cast<int>(list.size()) || list[static_cast<size_t>(i - 1)].stamp.shard.index != i)
      throw InputError(out + ": shard " + std::to_string(i) + "/" + std::to_string(count) + " is missing");

  // The parts' names, extras and transform (the target's), without the
  // parts' own identity.
  SceneContext scene = list.front().file->scene();
  if (!scene.asset_extras.empty()) {
    nlohmann::json extras = nlohmann::json::parse(scene.asset_extras);
    extras.erase("keysmith_shard");
    extras.erase(kSealKey);
    scene.asset_extras = extras.empty() ? "" : extras.dump();
  }
  GlbWriter writer(out, list.front().file->neutral(),
                   GlbWriter::Storage{list.front().stamp.reserve_json, "", "", list.front().stamp.normals, scene});
  int k = 0;
  for (const Part& p : list)
    for (int t = 0; t < static_cast<int>(p.file->names().size()); ++t, ++k)
      writer.add(writer.prepare_delta(p.file->names()[static_cast<size_t>(t)], p.file->delta(t), k));
  writer.finish();
}

}  // namespace keysmith
