// run_batch (include/keysmith/job.h), what `keysmith batch JOBS.json` runs:
// many transfer and retarget jobs from one manifest, with the work they
// share done once (host/api/job_runner.h).
//
//   {"jobs": [{"command": "retarget", "source": "capture/take1.glb",
//              "target": "chars/ogre.glb", "out": "out/ogre_take1.glb",
//              "examples": ["jawOpen", "eyeBlinkLeft"], "batch": 64}, ...]}
//
// Every key but "command" is a long option of that command without its
// dashes: a string or a number, true for a flag (false leaves it out), a list
// of strings for the options that take lists (only, examples). Relative paths
// are resolved against the manifest's folder. The whole manifest is checked
// before any job runs (no job writes over the manifest, an input or another
// job's output: check_manifest_files); a job that fails does not stop the
// others.
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>

#include "compute/math/parallel_for.h"
#include "host/analysis/report.h"
#include "host/api/job_options.h"
#include "host/api/job_runner.h"
#include "host/batch/job_state.h"
#include "host/batch/shards.h"
#include "host/core/atomic_file.h"
#include "host/core/errors.h"
#include "host/core/hash.h"
#include "host/core/input_file.h"
#include "host/method/poisson_system.h"

namespace keysmith {

namespace ks = keysmith;
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

struct ManifestJob {
  int index = 0;  // 1-based, in the manifest
  JobRequest spec;
  std::string describe() const { return "job " + std::to_string(index) + " (" + spec.command + " " + spec.out + ")"; }
};

// The manifest's jobs, each checked as its command checks its options.
// Throws InputError "<manifest>: job 2: <field>: <cause>".
std::vector<ManifestJob> read_manifest(const std::string& path, int threads, bool resume, bool quiet) {
  const std::string text = ks::read_regular_file(path);
  json root;
  try {
    root = json::parse(text);
  } catch (const std::exception& e) {
    // nlohmann's message without its "[json.exception.parse_error.101]" tag.
    std::string why = e.what();
    if (const size_t tag = why.find("] "); why.rfind("[json.exception.", 0) == 0 && tag != std::string::npos)
      why = why.substr(tag + 2);
    throw InputError(path + ": not JSON: " + why);
  }
  if (!root.is_object() || !root.contains("jobs") || !root["jobs"].is_array() || root["jobs"].empty())
    throw InputError(path + ": needs {\"jobs\": [...]} with at least one job");
  const fs::path base = fs::path(path).parent_path();
  std::vector<ManifestJob> jobs;
  std::map<std::string, int> outputs;
  for (size_t j = 0; j < root["jobs"].size(); ++j) {
    const json& entry = root["jobs"][j];
    const std::string where = path + ": job " + std::to_string(j + 1);
    if (!entry.is_object()) throw InputError(where + ": is not an object");
    if (!entry.contains("command") || !entry["command"].is_string())
      throw InputError(where + ": \"command\" (transfer or retarget) is missing");
    const std::string command = entry["command"].get<std::string>();
    if (command != "transfer" && command != "retarget")
      throw InputError(where + ": command '" + command + "' is not transfer or retarget");
    std::map<std::string, std::string> given;
    for (const auto& [key, value] : entry.items()) {
      if (key == "command") continue;
      const std::string field = where + ": \"" + key + "\"";
      const JobOption* option = nullptr;
      for (const JobOption* o : job_options_of(command))
        if (o->name == key) option = o;
      if (!option) throw InputError(field + ": not an option of " + command);
      if (option->kind == OptionKind::flag) {
        if (!value.is_boolean()) throw InputError(field + ": a flag takes true or false");
        if (value.get<bool>()) given[key] = "";
        continue;
      }
      const bool list = option->kind == OptionKind::list;
      std::string text_value;
      if (value.is_string()) {
        text_value = value.get<std::string>();
      } else if (value.is_number()) {
        text_value = value.dump();
      } else if (value.is_array() && list) {
        for (const json& item : value) {
          if (!item.is_string()) throw InputError(field + ": the list must hold strings");
          if (!text_value.empty()) text_value += ',';
          text_value += item.get<std::string>();
        }
      } else {
        throw InputError(field + (list ? ": takes a string or a list of strings" : ": takes a string or a number"));
      }
      if (option->kind == OptionKind::path && !(key == "regions" && is_region_keyword(text_value)) &&
          fs::path(text_value).is_relative())
        text_value = (base / text_value).lexically_normal().string();
      given[key] = text_value;
    }
    if (threads > 0 && !entry.contains("threads")) given["threads"] = std::to_string(threads);
    if (resume) given["resume"] = "";
    if (quiet) given["quiet"] = "";
    ManifestJob job;
    job.index = static_cast<int>(j + 1);
    try {
      job.spec = plan_job(command, given);
    } catch (const UsageError& e) {
      throw InputError(where + ": " + e.what());
    }
    if (const auto [it, fresh] = outputs.emplace(job.spec.out, job.index); !fresh)
      throw InputError(where + ": writes " + job.spec.out + ", as job " + std::to_string(it->second) + " does");
    jobs.push_back(std::move(job));
  }
  return jobs;
}

// A file by what it is, not how it is spelt: an existing file's device and
// inode (after symlinks), else its absolute path with the symlinks of its
// existing folders resolved.
std::string file_identity(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) return "inode " + std::to_string(st.st_dev) + ":" + std::to_string(st.st_ino);
  // A dangling symlink names the file it will create: follow it by hand.
  std::error_code ec;
  fs::path p = fs::absolute(path, ec);
  for (int hop = 0; hop < 40 && fs::is_symlink(fs::symlink_status(p, ec)); ++hop) {
    const fs::path to = fs::read_symlink(p, ec);
    if (ec) break;
    p = to.is_absolute() ? to : p.parent_path() / to;
  }
  const fs::path resolved = fs::weakly_canonical(p, ec);
  return "path " + (ec ? p.lexically_normal() : resolved).string();
}

// Refuses, before any job runs, a manifest whose jobs would destroy what
// they did not create: a job's output, report or resume state that is the
// manifest, the batch's report or resume record (JOBS.json.done), any job's input (source, target, markers,
// pairs, regions, correspondence cache) or another job's output, report or
// state, compared as files (file_identity), not as spelt.
void check_manifest_files(const std::string& manifest, const std::optional<std::string>& batch_report,
                          const std::string& batch_state, const std::vector<ManifestJob>& jobs) {
  struct Use {
    std::string what;  // "job 2's source"
    bool written;
  };
  std::map<std::string, std::vector<Use>> uses;
  uses[file_identity(manifest)].push_back({"the manifest", false});
  if (batch_report) uses[file_identity(*batch_report)].push_back({"the batch's --report", true});
  uses[file_identity(batch_state)].push_back({"the batch's resume record", true});
  for (const ManifestJob& job : jobs) {
    const std::string who = "job " + std::to_string(job.index) + "'s ";
    for (const JobOption* option : job_options_of(job.spec.command)) {
      if (option->kind != OptionKind::path) continue;
      const std::string path = option->value(job.spec);
      if (path.empty() || (option->name == "regions" && is_region_keyword(path))) continue;
      uses[file_identity(path)].push_back({who + option->name, option->role == OptionRole::output});
    }
    uses[file_identity(JobState::folder_for(job.spec.out))].push_back({who + "resume state", true});
  }
  for (const auto& [identity, list] : uses) {
    for (size_t a = 0; a < list.size(); ++a) {
      if (!list[a].written) continue;
      for (size_t b = 0; b < list.size(); ++b)
        if (b != a && (b < a || !list[b].written))
          throw InputError(manifest + ": " + list[a].what + " is " + list[b].what +
                           " (the same file); keysmith never writes over an input or another output");
    }
  }
}

// What a finished job's output is now, for --resume to compare with what it
// was: a file's size and hash; an OBJ folder's every file, by name, size and
// hash. "" when it is not there.
std::string output_digest(const std::string& out) {
  std::error_code ec;
  const fs::file_status status = fs::symlink_status(out, ec);
  if (fs::is_regular_file(status))
    return std::to_string(fs::file_size(out, ec)) + ":" + ks::hex64(ks::hash_file(out));
  if (!fs::is_directory(status)) return "";
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(out, ec)) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  std::uint64_t digest = 0;
  for (const fs::path& f : files) {
    const std::string entry = f.filename().string() + ":" + std::to_string(fs::file_size(f, ec)) + ":" +
                              (fs::is_regular_file(fs::symlink_status(f, ec)) ? ks::hex64(ks::hash_file(f.string())) : "?");
    digest = ks::hash_bytes(entry.data(), entry.size(), digest);
  }
  return std::to_string(files.size()) + " files:" + ks::hex64(digest);
}

// The batch's own state for --resume: which jobs finished, with the
// fingerprint of what each output was made from.
std::string batch_state_path(const std::string& manifest, const std::optional<ks::Shard>& shard) {
  std::string p = manifest;
  if (shard) p += ".shard-" + std::to_string(shard->index) + "-of-" + std::to_string(shard->count);
  return p + ".done";
}

}  // namespace

BatchSummary run_batch(const BatchRequest& request, JobObserver* given_observer) {
  static JobObserver silent;
  JobObserver& observer = given_observer ? *given_observer : silent;
  const std::string& manifest = request.manifest;
  std::optional<ks::Shard> shard;
  if (!request.shard.empty()) {
    try {
      shard = ks::parse_shard(request.shard);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
  }
  if (request.threads < 0 || request.threads > static_cast<int>(ks::max_threads()))
    throw UsageError("--threads needs a whole number from 1 to " + std::to_string(ks::max_threads()) + ", got '" +
                     std::to_string(request.threads) + "'");
  const std::optional<std::string> batch_report =
      request.report.empty() ? std::nullopt : std::optional<std::string>(request.report);
  const bool resume = request.resume, quiet = request.quiet;
  std::vector<ManifestJob> jobs = read_manifest(manifest, request.threads, resume, quiet);
  // Jobs an interrupted run of this batch finished, by output and fingerprint.
  const std::string done_path = batch_state_path(manifest, shard);
  check_manifest_files(manifest, batch_report, done_path, jobs);
  const ks::ShapeRange range = shard ? ks::shard_range(*shard, jobs.size()) : ks::ShapeRange{0, jobs.size()};
  // Each line: the output, its fingerprint, the job's exit code and what the
  // output was when the job ended (output_digest), checked again before the
  // job is skipped: an output truncated or replaced since is made again.
  struct Done {
    std::string fingerprint;
    int code = 0;
    std::string digest;
  };
  std::map<std::string, Done> done;
  if (resume) {
    std::ifstream in(done_path);
    for (std::string line; std::getline(in, line);) {
      std::istringstream fields(line);
      std::string out, id, digest;
      int code = 0;
      if (fields >> std::quoted(out) >> id >> code >> std::quoted(digest)) done[out] = {id, code, digest};
    }
  } else {
    std::error_code ec;
    fs::remove(done_path, ec);
  }

  SharedWork shared;
  const int factored_before = ks::PoissonSystem::factorisations();
  json summary = json::array();
  int not_ok = 0;
  for (size_t k = range.begin; k < range.end; ++k) {
    const ManifestJob& job = jobs[k];
    json entry = {{"job", job.index}, {"command", job.spec.command}, {"out", job.spec.out}};
    const std::string label = "job " + std::to_string(job.index) + "/" + std::to_string(jobs.size()) + ": ";
    try {
      // Finished by the run this one resumes, from the same inputs and options?
      bool finished = false;
      if (const auto it = done.find(job.spec.out); it != done.end() && fs::exists(job.spec.out)) {
        finished = it->second.fingerprint == job_state_id(job.spec, shared);
        if (finished && output_digest(job.spec.out) != it->second.digest) {
          finished = false;
          if (!quiet)
            observer.line(JobObserver::Line::note,
                          label + job.spec.out + " changed since the run this one resumes finished it; made again");
        }
      }
      if (finished) {
        // Its shapes that failed then would fail again: it stays partial.
        const bool partial = done[job.spec.out].code != 0;
        entry["status"] = partial ? "done earlier, partial" : "done earlier";
        if (partial) ++not_ok;
        if (!quiet) observer.line(JobObserver::Line::summary, label + "done by the run this one resumes: " + job.spec.out);
      } else {
        const JobSummary outcome = execute_job(job.spec, shared, observer, label);
        const int code = outcome.exit_code;
        entry["status"] = code == 0 ? "ok" : "partial";
        entry["shapes"] = outcome.shapes;
        entry["failed"] = outcome.failed;
        entry["seconds"] = outcome.seconds;
        if (code != 0) ++not_ok;
        std::ofstream(done_path, std::ios::app) << std::quoted(job.spec.out) << " " << outcome.fingerprint << " "
                                                << code << " " << std::quoted(output_digest(job.spec.out)) << "\n";
      }
    } catch (const std::exception& e) {
      // One error line, as the job alone would print, and the batch goes on.
      observer.failed();
      observer.line(JobObserver::Line::error, job.describe() + ": " + e.what());
      entry["status"] = "failed";
      entry["error"] = e.what();
      ++not_ok;
    }
    summary.push_back(entry);
  }

  json report;
  report["format_version"] = ks::kReportFormatVersion;  // docs/schemas/batch-report.schema.json
  report["keysmith_version"] = KEYSMITH_VERSION;
  report["manifest"] = manifest;
  report["shard"] = request.shard;
  report["jobs"] = summary;
  report["factorisations"] = ks::PoissonSystem::factorisations() - factored_before;
  report["failed_jobs"] = not_ok;
  if (batch_report) ks::write_text_atomically(*batch_report, report.dump(2) + "\n");
  if (not_ok == 0) {
    std::error_code ec;
    fs::remove(done_path, ec);
  }
  BatchSummary result;
  result.jobs = range.end - range.begin;
  result.failed_jobs = static_cast<size_t>(not_ok);
  result.factorisations = report["factorisations"].get<int>();
  result.exit_code = not_ok > 0 ? kPartialExitCode : 0;
  if (!quiet)
    observer.line(JobObserver::Line::summary,
                  "batch: " + std::to_string(result.jobs) + " jobs, " + std::to_string(result.jobs - result.failed_jobs) +
                      " ok, " + std::to_string(not_ok) + " failed or partial (" +
                      std::to_string(result.factorisations) + " systems factored)");
  return result;
}

}  // namespace keysmith
