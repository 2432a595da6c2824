// Every JSON report keysmith writes, built in one place: the job report of
// transfer and retarget (`--report`), the evaluation report (`evaluate
// --report`) and the suggestion report (`suggest --report`). Each returns the
// document as text, ending in a newline; writing it is the caller's.
#pragma once

#include <cstdio>
#include <string>
#include <vector>

#include "host/analysis/evaluate.h"
#include "host/analysis/suggest.h"
#include "host/io/regions.h"
#include "host/method/pipeline.h"

namespace keysmith {

// Every JSON report carries "format_version": this number, raised whenever a
// member is renamed, removed or changes meaning (a new member does not raise
// it). Each report's JSON Schema is in docs/schemas/ (job-report,
// batch-report, evaluate-report, suggest-report), and the tests validate what
// they write against it.
inline constexpr int kReportFormatVersion = 1;

// Per shape its name, status, solve residual and per-region weights; timings
// per stage; notes; the mirror map's residual. For a job run without a sink
// (JobResult::shapes holds every result).
std::string report_json(const JobResult& result);

// One shape's entry of the job report, as JSON text.
std::string shape_report_entry(const ShapeResult& shape);

// The same report written while the job runs, for jobs too large to hold:
// each shape's entry goes to a temporary file beside `path` as it arrives,
// and finish() writes the job's summary and the entries into `path`
// atomically. Destroyed before finish(), it leaves nothing behind.
class JobReportWriter {
 public:
  // Throws InputError when the entries file cannot be made. `entries_path`:
  // where the entries wait until finish() (default: a temporary file beside
  // `path`); a job's state folder, so that a killed job leaves nothing else.
  explicit JobReportWriter(std::string path, std::string entries_path = "");
  ~JobReportWriter();
  JobReportWriter(const JobReportWriter&) = delete;
  JobReportWriter& operator=(const JobReportWriter&) = delete;

  void add(const ShapeResult& shape) { add_entry(shape_report_entry(shape)); }
  // An entry shape_report_entry made (kept from a resumed run, say).
  void add_entry(const std::string& entry);
  // `summary` is the job's result (its `shapes` are not read).
  void finish(const JobResult& summary);

 private:
  std::string path_, entries_path_;
  std::FILE* entries_ = nullptr;
  size_t count_ = 0;
};

// The scores of `result` (and of `baseline` when given); with `regions`, the
// per-region scores and the labels' source.
std::string evaluation_json(const Evaluation& result, const Evaluation* baseline, const Regions* regions);

// The ranking of `suggest` for the source at `source_path`.
std::string suggestion_json(const std::string& source_path, int region_count, bool mirror,
                            const SuggestionRanking& ranking);

}  // namespace keysmith
