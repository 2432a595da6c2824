// A long job's progress on stderr. On a terminal: one line redrawn in place
// (after each batch, and twice a second), a bar with shapes done / total,
// shapes per second and the time left. To a
// log (no terminal: a file, CI, a cluster's job output): a plain line at
// least every $KEYSMITH_PROGRESS_SECONDS (default 10) seconds, set-up
// included, and one at the end. Quiet: nothing.
#pragma once

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <condition_variable>
#include <cstddef>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

namespace keysmith::cli {

// The log line interval from $KEYSMITH_PROGRESS_SECONDS: a finite number of
// seconds from kMinProgressSeconds to kMaxProgressSeconds, else nothing
// (unset, or not such a number: the command line refuses it as a usage
// error before a job starts, cli::check_environment).
inline constexpr double kMinProgressSeconds = 0.01, kMaxProgressSeconds = 86400.0;
inline std::optional<double> environment_progress_seconds() {
  const char* env = std::getenv("KEYSMITH_PROGRESS_SECONDS");
  if (!env || !*env) return std::nullopt;
  char* end = nullptr;
  const double value = std::strtod(env, &end);
  if (*end != '\0' || !std::isfinite(value) || value < kMinProgressSeconds || value > kMaxProgressSeconds)
    return std::nullopt;
  return value;
}

class Progress {
 public:
  enum class Mode { quiet, terminal, log };
  // terminal when stderr is one, else log; quiet when asked.
  static Mode mode_for(bool quiet);

  // `total` shapes, of which `done_before` were done by an earlier run
  // (resumed): they count as done but not in the rate.
  Progress(std::string label, size_t total, size_t done_before, Mode mode);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  // `shapes` more finished, `failed` of them failed.
  void advance(size_t shapes, size_t failed);
  // Prints `line` (with its newline) without breaking the bar.
  void print_line(const std::string& line);
  // The closing line; nothing is printed after it.
  void finish();
  // Stops without a closing line (the job failed; its error says so). The
  // destructor does this when finish() was not called.
  void abandon();

 private:
  std::string status() const;  // under mutex_
  void draw();                 // under mutex_
  void tick();                 // the timer thread: a log line, or the bar redrawn
  void stop(bool closing_line);

  std::string label_;
  size_t total_, before_, done_ = 0, failed_ = 0;
  Mode mode_;
  std::chrono::steady_clock::time_point start_, last_draw_;
  std::chrono::duration<double> interval_;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool finished_ = false;
  std::thread ticker_;
};

}  // namespace keysmith::cli

#include <memory>

#include "keysmith/job.h"

namespace keysmith::cli {

// A job's lines and progress on the terminal, as the command prints them:
// the summary on stdout, `warning:`, `note:`, `time:` and `error:` lines on
// stderr (one line each, control characters escaped), and a Progress bar or
// log line while the shapes run.
class TerminalObserver final : public JobObserver {
 public:
  explicit TerminalObserver(bool quiet) : quiet_(quiet) {}
  void started(const std::string& label, size_t total, size_t resumed) override;
  void advanced(size_t done, size_t failed) override;
  void finished() override;
  void failed() override;
  void line(Line kind, const std::string& text) override;

 private:
  bool quiet_;
  std::unique_ptr<Progress> progress_;
};

}  // namespace keysmith::cli
