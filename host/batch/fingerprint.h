// What a job's output depends on, as named entries: each input file's
// contents (hashed) and every option that changes the result. Two runs with
// equal fingerprints write the same bytes, so a resumed run may continue the
// output of a killed one, and shards of one run may be merged.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace keysmith {

class Fingerprint {
 public:
  // `role` names the entry in messages ("source", "--examples").
  void add_file(const std::string& role, const std::string& path);  // its size and content hash
  void add_value(const std::string& role, const std::string& value);

  // 16 hex digits over every entry, in order.
  std::string id() const;
  // One JSON object, {"role": "value", ...}.
  std::string to_json() const;
  // The fingerprint to_json wrote; empty when `text` is not one.
  static Fingerprint from_json(const std::string& text);
  bool empty() const { return entries_.empty(); }

  // What differs from `before`, for a message: "the source changed",
  // "--examples changed (jawOpen,eyeBlink_L before)"; empty when equal.
  std::string difference(const Fingerprint& before) const;

 private:
  std::vector<std::pair<std::string, std::string>> entries_;
  std::vector<bool> is_file_;
};

}  // namespace keysmith
