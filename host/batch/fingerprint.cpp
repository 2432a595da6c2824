#include "host/batch/fingerprint.h"

#include <algorithm>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "host/core/hash.h"

namespace keysmith {

void Fingerprint::add_file(const std::string& role, const std::string& path) {
  std::string value;
  if (std::filesystem::is_directory(path)) {
    // An OBJ folder: every file in it, by name.
    std::vector<std::filesystem::path> files;
    for (const auto& e : std::filesystem::directory_iterator(path))
      if (e.is_regular_file()) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    Hasher h;
    for (const auto& f : files) {
      h.update(f.filename().string());
      h.update(hex64(hash_file(f.string())));
    }
    value = "folder " + hex64(h.digest());
  } else {
    value = std::to_string(std::filesystem::file_size(path)) + " bytes " + hex64(hash_file(path));
  }
  entries_.emplace_back(role, value);
  is_file_.push_back(true);
}

void Fingerprint::add_value(const std::string& role, const std::string& value) {
  entries_.emplace_back(role, value);
  is_file_.push_back(false);
}

std::string Fingerprint::id() const {
  Hasher h;
  for (const auto& [role, value] : entries_) {
    h.update(role);
    h.update("=", 1);
    h.update(value);
    h.update("\n", 1);
  }
  return hex64(h.digest());
}

std::string Fingerprint::to_json() const {
  nlohmann::json j = nlohmann::json::array();
  for (size_t i = 0; i < entries_.size(); ++i)
    j.push_back({{"role", entries_[i].first}, {"value", entries_[i].second}, {"file", bool(is_file_[i])}});
  return j.dump(1) + "\n";
}

Fingerprint Fingerprint::from_json(const std::string& text) {
  Fingerprint f;
  try {
    const nlohmann::json j = nlohmann::json::parse(text);
    for (const auto& e : j) {
      f.entries_.emplace_back(e.at("role").get<std::string>(), e.at("value").get<std::string>());
      f.is_file_.push_back(e.at("file").get<bool>());
    }
  } catch (const std::exception&) {
    return {};
  }
  return f;
}

std::string Fingerprint::difference(const Fingerprint& before) const {
  if (before.empty()) return "the saved state is unreadable";
  for (size_t i = 0; i < entries_.size(); ++i) {
    // Named, not a structured binding: clang 14 cannot capture those in a lambda.
    const std::string& role = entries_[i].first;
    const std::string& value = entries_[i].second;
    const auto it =
        std::find_if(before.entries_.begin(), before.entries_.end(), [&](const auto& e) { return e.first == role; });
    if (it == before.entries_.end()) return role + " was not given before";
    if (it->second != value)
      return is_file_[i] ? "the " + role + " changed"
                         : role + " changed (" + it->second + " before, " + value + " now)";
  }
  for (const auto& entry : before.entries_) {
    const std::string& role = entry.first;
    if (std::none_of(entries_.begin(), entries_.end(), [&](const auto& e) { return e.first == role; }))
      return role + " was given before and is not now";
  }
  return "";
}

}  // namespace keysmith
