#include "host/batch/job_state.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <vector>

#include "host/core/atomic_file.h"
#include "host/core/errors.h"

namespace keysmith {
namespace fs = std::filesystem;

namespace {

std::string entry_line(const JobState::Entry& e) {
  nlohmann::json j;
  j["name"] = e.name;
  if (e.output) j["output"] = nlohmann::json::parse(*e.output);
  if (!e.error.empty()) j["error"] = e.error;
  j["report"] = nlohmann::json::parse(e.report);  // compact here, re-indented when read
  return j.dump() + "\n";
}

std::optional<JobState::Entry> parse_line(const std::string& line) {
  try {
    const nlohmann::json j = nlohmann::json::parse(line);
    JobState::Entry e;
    e.name = j.at("name").get<std::string>();
    if (const auto o = j.find("output"); o != j.end()) e.output = o->dump();
    if (const auto err = j.find("error"); err != j.end()) e.error = err->get<std::string>();
    e.report = j.at("report").dump(2);
    return e;
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

// Why an earlier state folder cannot be trusted as it stands, or "": the
// folder must be a folder (not a symlink to one), fingerprint.json and the
// journal regular files, the data a regular file (a GLB's) or a folder (an
// OBJ folder's). Anything else (a symlink that would send writes elsewhere,
// a FIFO that would hang the reads) makes the job start afresh.
std::string untrusted_state(const std::string& folder) {
  std::error_code ec;
  if (fs::symlink_status(folder, ec).type() != fs::file_type::directory) return folder + " is not a folder";
  for (const char* name : {"fingerprint.json", "journal", "data"}) {
    const fs::path p = fs::path(folder) / name;
    const fs::file_type type = fs::symlink_status(p, ec).type();
    if (type == fs::file_type::not_found || type == fs::file_type::regular) continue;
    if (type == fs::file_type::directory && std::string(name) == "data") continue;
    return p.string() + " is not a regular file";
  }
  return "";
}

[[noreturn]] void cannot_write(const std::string& what, const std::string& why) {
  throw InputError(what + ": cannot write: " + why);
}

}  // namespace

JobState::JobState(const std::string& out, const Fingerprint& fingerprint, bool resume)
    : folder_(folder_for(out)), journal_path_(folder_for(out) + "/journal") {
  std::error_code ec;
  const std::string fingerprint_path = folder_ + "/fingerprint.json";
  // One run per output at a time: the state folder itself is locked (flock on
  // the folder, released by the kernel whatever ends the process), before
  // anything in it is read or removed. Not a folder (a symlink, a file): not
  // ours to follow, replaced.
  const bool existed = fs::symlink_status(folder_, ec).type() == fs::file_type::directory;
  if (!existed) fs::remove_all(folder_, ec);
  fs::create_directory(folder_, ec);  // beside the output, in its folder, which must exist: not made here
  if (ec) cannot_write(out, ec.message());
  lock_fd_ = ::open(folder_.c_str(), O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
  if (lock_fd_ < 0) cannot_write(folder_, std::strerror(errno));
  if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
    ::close(lock_fd_);
    lock_fd_ = -1;
    throw InputError(out + ": another keysmith run is writing it (its state " + folder_ +
                     " is locked); wait for that run to end, or stop it");
  }
  const std::string untrusted = resume && existed ? untrusted_state(folder_) : "";
  if (!untrusted.empty()) {
    restart_reason_ = "the saved state cannot be trusted (" + untrusted + ")";
  } else if (resume && existed) {
    std::ifstream in(fingerprint_path, std::ios::binary);
    std::stringstream text;
    text << in.rdbuf();
    const std::string why = fingerprint.difference(Fingerprint::from_json(text.str()));
    if (why.empty()) {
      resumed_ = true;
      std::ifstream journal(journal_path_, std::ios::binary);
      std::string line;
      long offset = 0;
      // Only lines that end in a newline: the last may have been cut short.
      while (std::getline(journal, line) && !journal.eof()) {
        const auto entry = parse_line(line);
        if (!entry) break;
        offset += static_cast<long>(line.size()) + 1;
        finished_.push_back(*entry);
        line_end_.push_back(offset);
      }
    } else {
      restart_reason_ = why;
    }
  } else if (resume) {
    restart_reason_ = "no earlier run of it was found";
  }
  if (!resumed_) {
    // Afresh: the locked folder stays, what was in it goes.
    std::vector<fs::path> old;
    for (const auto& e : fs::directory_iterator(folder_, ec)) old.push_back(e.path());
    for (const fs::path& p : old) fs::remove_all(p, ec);
  }
  // A fresh state that cannot be set up (a full disk) leaves nothing behind.
  const auto give_up = [&](const std::string& what, const std::string& why) {
    if (!resumed_) fs::remove_all(folder_, ec);
    cannot_write(what, why);
  };
  if (!resumed_) {
    // Written whole before anything else: a state without it is not resumed.
    try {
      write_text_atomically(fingerprint_path, fingerprint.to_json());
    } catch (const std::exception& e) {
      give_up(folder_, e.what());
    }
  }
  keep_first(finished_.size());  // cuts a torn last line off
  // Never through a symlink (untrusted_state vetted what was there).
  const int fd = ::open(journal_path_.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0666);
  journal_ = fd >= 0 ? ::fdopen(fd, "ab") : nullptr;
  if (!journal_) {
    const std::string why = std::strerror(errno);
    if (fd >= 0) ::close(fd);
    give_up(journal_path_, why);
  }
}

JobState::~JobState() {
  if (journal_) std::fclose(journal_);
  if (lock_fd_ >= 0) ::close(lock_fd_);
}

std::vector<std::string> JobState::output_records() const {
  std::vector<std::string> records;
  for (const Entry& e : finished_)
    if (e.output) records.push_back(*e.output);
  return records;
}

void JobState::keep_first(size_t count) {
  finished_.resize(std::min(count, finished_.size()));
  line_end_.resize(finished_.size());
  const long end = line_end_.empty() ? 0 : line_end_.back();
  if (journal_) std::fflush(journal_);
  std::error_code ec;
  if (fs::exists(journal_path_, ec) && ::truncate(journal_path_.c_str(), end) != 0)
    cannot_write(journal_path_, std::strerror(errno));
}

void JobState::add(const Entry& entry) {
  queued_ += entry_line(entry);
  ++added_;
}

void JobState::flush() {
  if (queued_.empty()) return;
  if (std::fwrite(queued_.data(), 1, queued_.size(), journal_) != queued_.size() || std::fflush(journal_) != 0)
    cannot_write(journal_path_, "disk full or I/O error");
  queued_.clear();
  journaled_ = added_;
}

void JobState::remove() {
  if (journal_) std::fclose(journal_);
  journal_ = nullptr;
  std::error_code ec;
  fs::remove_all(folder_, ec);
  if (lock_fd_ >= 0) ::close(lock_fd_);  // after the folder is gone: no other run takes it half-removed
  lock_fd_ = -1;
}

}  // namespace keysmith
