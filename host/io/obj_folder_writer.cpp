#include "host/io/obj_folder_writer.h"

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "host/core/atomic_file.h"
#include "host/core/errors.h"
#include "host/core/hash.h"
#include "host/io/obj_io.h"
#include "host/io/validate.h"

namespace keysmith {
namespace fs = std::filesystem;

namespace {

[[noreturn]] void fail(const std::string& folder, const std::string& why) {
  throw InputError(folder + ": cannot write: " + why);
}

// A shape's file name: not empty, no folder part, not the neutral's.
bool usable_name(const std::string& name) {
  return !(name.empty() || name == "." || name == ".." ||
           name.find_first_of(std::string("/\\\0", 3)) != std::string::npos || name == "Neutral");
}

// Writes `file` anew: whatever is there first goes, so that a symlink left in
// a resumed staging folder is replaced, never written through.
void write_fresh_obj(const fs::path& file, const Eigen::MatrixXd& V, const Eigen::MatrixXi& F) {
  std::error_code ec;
  fs::remove(file, ec);
  write_obj(file.string(), V, F);
}

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace

bool obj_folder_replaceable(const std::string& folder, std::string& why) {
  std::error_code ec;
  const fs::file_status status = fs::symlink_status(folder, ec);
  if (ec || status.type() == fs::file_type::not_found) return true;
  if (status.type() != fs::file_type::directory) {
    why = "it is not a folder";
    return false;
  }
  bool marked = false;
  std::string other;
  int entries = 0;
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    ++entries;
    const fs::path& p = it->path();
    const fs::file_status s = it->symlink_status(ec);
    if (p.filename() == kObjFolderMark && fs::is_regular_file(s))
      marked = true;
    else if (!(fs::is_regular_file(s) && p.extension() == ".obj") && other.empty())
      other = p.filename().string();
  }
  if (ec) {
    why = "cannot list it: " + ec.message();
    return false;
  }
  if (entries == 0 || (marked && other.empty())) return true;
  why = marked ? "it holds '" + other + "', which keysmith did not write"
               : "it holds " + std::to_string(entries) + " entries that are no keysmith output (" +
                     (other.empty() ? std::string("OBJ files without keysmith's mark") : "'" + other + "'") + ")";
  return false;
}

ObjFolderWriter::ObjFolderWriter(const std::string& folder, const Mesh& neutral, const std::string& staging)
    : folder_(folder),
      staging_(staging.empty() ? folder + ".tmp-" + std::to_string(::getpid()) : staging),
      F_(neutral.F),
      vertex_count_(neutral.V.rows()),
      persistent_(!staging.empty()) {
  validate_neutral(neutral, folder);
  remove_stale_temporaries(folder);
  std::error_code ec;
  if (!persistent_) fs::remove_all(staging_, ec);
  fs::create_directory(staging_, ec);
  if (ec) fail(folder_, ec.message());
  write_fresh_obj(fs::path(staging_) / "Neutral.obj", neutral.V, neutral.F);
}

ObjFolderWriter::~ObjFolderWriter() {
  std::error_code ec;
  if (!finished_ && !persistent_) fs::remove_all(staging_, ec);
}

ObjFolderWriter::Record ObjFolderWriter::add(const std::string& name, const Eigen::MatrixXd& positions) {
  const int k = static_cast<int>(names_.size());
  if (!usable_name(name))
    fail(folder_, "shape " + std::to_string(k) + " '" + name + "' is not usable as a file name");
  if (std::find(names_.begin(), names_.end(), name) != names_.end())
    fail(folder_, "shape " + std::to_string(k) + " '" + name + "' is there already");
  validate_shape(positions, vertex_count_, k, name, folder_);
  const fs::path file = fs::path(staging_) / (name + ".obj");
  write_fresh_obj(file, positions, F_);
  names_.push_back(name);
  const std::string bytes = read_file(file);
  return {name, hash_bytes(bytes.data(), bytes.size())};
}

size_t ObjFolderWriter::resume(const std::vector<Record>& done) {
  size_t taken = 0;
  for (const Record& r : done) {
    if (!usable_name(r.name) || std::find(names_.begin(), names_.end(), r.name) != names_.end()) break;
    const fs::path file = fs::path(staging_) / (r.name + ".obj");
    std::error_code ec;
    if (!fs::is_regular_file(fs::symlink_status(file, ec))) break;  // not through a symlink, never a FIFO
    const std::string bytes = read_file(file);
    if (hash_bytes(bytes.data(), bytes.size()) != r.hash) break;
    names_.push_back(r.name);
    ++taken;
  }
  // Files of shapes not taken (written after the last confirmed one) go,
  // and anything that is no regular file.
  std::error_code ec;
  std::vector<fs::path> stale;
  for (const auto& e : fs::directory_iterator(staging_, ec)) {
    const std::string stem = e.path().stem().string();
    const bool regular = fs::is_regular_file(e.symlink_status(ec));
    if (!regular ||
        (e.path().filename() != "Neutral.obj" && std::find(names_.begin(), names_.end(), stem) == names_.end()))
      stale.push_back(e.path());
  }
  for (const fs::path& p : stale) fs::remove_all(p, ec);
  return taken;
}

void ObjFolderWriter::finish() {
  std::error_code ec;
  write_text_atomically((fs::path(staging_) / kObjFolderMark).string(),
                        "keysmith OBJ folder output: a later keysmith run may replace this folder\n");
  std::string why;
  if (!obj_folder_replaceable(folder_, why)) fail(folder_, why + "; keysmith replaces only an empty folder or its own");
  if (fs::exists(folder_, ec)) {
    // rename() does not replace a folder that holds files: move it aside first.
    const std::string old = folder_ + ".old-" + std::to_string(::getpid());
    fs::rename(folder_, old, ec);
    if (ec) fail(folder_, ec.message());
    fs::rename(staging_, folder_, ec);
    if (ec) {
      fs::rename(old, folder_);
      fail(folder_, ec.message());
    }
    fs::remove_all(old, ec);
  } else {
    fs::rename(staging_, folder_, ec);
    if (ec) fail(folder_, ec.message());
  }
  finished_ = true;
}

}  // namespace keysmith
