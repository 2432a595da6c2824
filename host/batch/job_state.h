// A job's state while it runs, kept beside its output so that a run killed at
// any moment (kill -9, a pre-empted node, power loss) can be continued with
// --resume: the folder "<out>.partial" holds
//   fingerprint.json  what the output depends on (fingerprint.h)
//   data              the output's data so far (a GLB's data file, an OBJ
//                     folder's files: output_writer.h)
//   journal           one JSON line per finished shape, in output order: its
//                     output record (none for a failed shape), its report
//                     entry and error line.
// The journal is appended after each batch's data are written; a line is
// trusted only when it is complete and its shape's bytes in the data file
// hash to what it says (OutputWriter::resume), so a torn write or data the
// kernel had not yet written out are redone rather than believed. The folder
// is removed when the job completes.
#pragma once

#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "host/batch/fingerprint.h"

namespace keysmith {

class JobState {
 public:
  struct Entry {
    std::string name;                   // output name
    std::optional<std::string> output;  // the output writer's record; absent: the shape failed
    std::string error;                  // the failed shape's error line (without "error: ")
    std::string report;                 // its report entry (JSON text)
  };

  // The state for the output `out`, locked for this run (another run of the
  // same output is refused with InputError "<out>: another keysmith run is
  // writing it ..." until this one ends). Without `resume`, an earlier state
  // is removed and the job starts afresh. With it, an earlier state whose
  // fingerprint equals `fingerprint` is continued; any other is removed, and
  // restart_reason() says why. Throws InputError "<out>: cannot write:
  // <reason>" when the folder cannot be made (the output's folder is missing,
  // say).
  JobState(const std::string& out, const Fingerprint& fingerprint, bool resume);
  ~JobState();
  JobState(const JobState&) = delete;
  JobState& operator=(const JobState&) = delete;

  static std::string folder_for(const std::string& out) { return out + ".partial"; }
  const std::string& folder() const { return folder_; }
  std::string data_path() const { return folder_ + "/data"; }
  // Non-empty when --resume found a state it could not continue: why.
  const std::string& restart_reason() const { return restart_reason_; }
  // Whether an earlier state was found and continued (even with no entry).
  bool resumed() const { return resumed_; }

  // The journal's complete lines, in order.
  const std::vector<Entry>& finished() const { return finished_; }
  // The output records among them, in order, for OutputWriter::resume.
  std::vector<std::string> output_records() const;
  // Keeps only the first `count` entries (the writer could not confirm the
  // data of the rest); the journal file is cut there too.
  void keep_first(size_t count);

  // Queues one shape's entry; flush() appends the queued lines in one write.
  void add(const Entry& entry);
  void flush();
  // Whether any finished shape is on record in the journal (resumed, or
  // added and flushed): what a --resume could take over.
  bool has_entries() const { return !finished_.empty() || journaled_ > 0; }
  // The job is complete: removes the folder.
  void remove();

 private:
  std::string folder_, journal_path_;
  std::vector<Entry> finished_;
  std::vector<long> line_end_;  // the journal's byte offset after each finished entry
  std::string queued_;
  size_t added_ = 0, journaled_ = 0;
  std::FILE* journal_ = nullptr;
  int lock_fd_ = -1;  // the state folder, flock'ed: one run per output at a time
  std::string restart_reason_;
  bool resumed_ = false;
};

}  // namespace keysmith
