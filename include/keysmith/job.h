// File jobs, as `keysmith transfer`, `retarget` and `batch` run them: inputs
// read shape by shape, the output written as results arrive (a GLB or an OBJ
// folder), a resumable state beside it, shards for `keysmith merge`, and the
// work that jobs of one run share (a target read and factored once, a
// correspondence solved once, the backend set up once) done once.
//
//   keysmith::JobRequest job;
//   job.command = "retarget";
//   job.source = "capture/take1.glb";
//   job.target = "chars/ogre.glb";
//   job.out = "out/ogre_take1.glb";
//   job.options.markers = "markers.txt";
//   keysmith::JobRunner runner;               // one per batch of jobs
//   keysmith::JobSummary s = runner.run(job); // s.exit_code: 0, or 4 when some shapes failed
#pragma once

#include <cstddef>
#include <memory>
#include <string>

#include "keysmith/errors.h"
#include "keysmith/export.h"
#include "keysmith/options.h"

namespace keysmith {

struct JobRequest {
  std::string command = "retarget";  // "transfer" or "retarget"
  std::string source, target;        // files or OBJ folders
  std::string out;                   // a .glb, or a folder for OBJ files
  std::string report;                // the JSON report (docs/schemas/job-report.schema.json); "" none
  std::string source_mesh, target_mesh;  // which mesh of a glTF file with several; "" the only one
  RetargetOptions options;           // a transfer reads only its TransferOptions part
  bool normals = true;               // false: a GLB without normals (--no-normals)
  std::string shard;                 // "I/N": the I-th of N parts of the shapes, for merge; "" all
  bool resume = false;               // continue a killed run from the shapes it finished
  bool quiet = false, verbose = false;  // what the observer is told: errors only; also stage times
};

// What a job tells its caller as it runs: the lines the command prints and
// its progress. Called on the calling thread, except advanced() and line()
// with Line::error, which may come from the job's writer thread (one at a
// time).
class KEYSMITH_API JobObserver {
 public:
  enum class Line {
    summary,  // the job's one-line result (the command's stdout)
    warning,  // a result a user should look at
    note,     // a fact a user should know
    time,     // a stage's time (JobRequest::verbose)
    error,    // a shape that failed
    kept,     // where a stopped job's finished shapes are kept for resume (said even when quiet)
  };
  virtual ~JobObserver();
  // `total` shapes in this job (or shard), `resumed` of them done by the run it resumes.
  virtual void started(const std::string& label, std::size_t total, std::size_t resumed);
  // `done` more shapes finished, `failed` of them failed.
  virtual void advanced(std::size_t done, std::size_t failed);
  // The job's shapes are done (its summary lines follow).
  virtual void finished();
  // The job stopped with an error after started(): its error follows (from
  // the runner's caller, or as a batch's error line).
  virtual void failed();
  // One line of text, without its newline or its "note: " / "error: " prefix.
  virtual void line(Line kind, const std::string& text);
};

// The exit code of a job or batch that did part of its work: some shapes (or
// jobs) failed, each said, and the others were written (README, "Exit codes").
inline constexpr int kPartialExitCode = 4;

struct JobSummary {
  int exit_code = 0;  // 0, or kPartialExitCode when some shapes failed and the others were written
  int shapes = 0, failed = 0;
  double seconds = 0;
  std::string fingerprint;  // what the output depends on (host/batch/fingerprint.h), an id
};

// Runs jobs, keeping what they share. Not to be used from two threads at once.
class KEYSMITH_API JobRunner {
 public:
  JobRunner();
  ~JobRunner();
  JobRunner(const JobRunner&) = delete;
  JobRunner& operator=(const JobRunner&) = delete;
  // Checks the request (UsageError), refuses outputs that would overwrite an
  // input or a folder keysmith did not write (InputError), then runs it.
  // Throws the typed errors of errors.h; a shape that fails does not stop
  // the others (exit_code 4).
  JobSummary run(const JobRequest& request, JobObserver* observer = nullptr);

  struct Shared;

 private:
  std::unique_ptr<Shared> shared_;
};

// How a batch of jobs (`keysmith batch JOBS.json`) is run.
struct BatchRequest {
  std::string manifest;  // {"jobs": [{"command": "retarget", "source": ..., ...}, ...]} (README, "Batch jobs")
  std::string report;    // the batch report (docs/schemas/batch-report.schema.json); "" none
  std::string shard;     // "I/N": the I-th of N parts of the jobs
  int threads = 0;       // for jobs that do not say; 0: every core
  bool resume = false, quiet = false;
};
struct BatchSummary {
  int exit_code = 0;  // 0, or 4 when a job failed or was partial (the others ran)
  std::size_t jobs = 0, failed_jobs = 0;
  int factorisations = 0;  // systems factored: one per target and correspondence
};
// The whole manifest is checked before any job runs (InputError "<manifest>:
// job 2: <field>: <cause>", and no job writes over the manifest, an input or
// another job's output); a job that fails does not stop the others.
KEYSMITH_API BatchSummary run_batch(const BatchRequest& request, JobObserver* observer = nullptr);

}  // namespace keysmith
