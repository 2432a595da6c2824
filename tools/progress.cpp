#include "tools/progress.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace keysmith::cli {
namespace {

std::string clock_text(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const long s = std::lround(seconds);
  char text[32];
  if (s >= 3600)
    std::snprintf(text, sizeof text, "%ld:%02ld:%02ld", s / 3600, s / 60 % 60, s % 60);
  else
    std::snprintf(text, sizeof text, "%ld:%02ld", s / 60, s % 60);
  return text;
}

}  // namespace

Progress::Mode Progress::mode_for(bool quiet) {
  if (quiet) return Mode::quiet;
  return ::isatty(STDERR_FILENO) ? Mode::terminal : Mode::log;
}

Progress::Progress(std::string label, size_t total, size_t done_before, Mode mode)
    : label_(std::move(label)),
      total_(total),
      before_(done_before),
      mode_(mode),
      start_(std::chrono::steady_clock::now()),
      interval_(10.0) {
  if (const std::optional<double> seconds = environment_progress_seconds())
    interval_ = std::chrono::duration<double>(*seconds);
  const std::lock_guard<std::mutex> lock(mutex_);
  if (mode_ == Mode::terminal) {
    draw();
    interval_ = std::chrono::duration<double>(0.5);  // the bar's clock moves during a long set-up or batch too
  }
  if (mode_ == Mode::log && before_ > 0)
    std::fprintf(stderr, "%s: resuming after %zu of %zu shapes\n", label_.c_str(), before_, total_);
  if (mode_ != Mode::quiet) ticker_ = std::thread([this] { tick(); });
}

Progress::~Progress() { abandon(); }

std::string Progress::status() const {
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const size_t done = before_ + done_;
  const double rate = elapsed > 0 ? static_cast<double>(done_) / elapsed : 0.0;
  char text[256];
  if (done_ == 0) {
    std::snprintf(text, sizeof text, "%zu/%zu shapes, setting up (%s)", done, total_, clock_text(elapsed).c_str());
  } else {
    std::snprintf(text, sizeof text, "%zu/%zu shapes%s, %.1f shapes/s, %s left", done, total_,
                  failed_ ? (" (" + std::to_string(failed_) + " failed)").c_str() : "", rate,
                  clock_text(static_cast<double>(total_ - std::min(total_, done)) / rate).c_str());
  }
  return text;
}

void Progress::draw() {
  const size_t done = before_ + done_;
  constexpr int width = 24;
  const int filled = total_ ? static_cast<int>(width * std::min(done, total_) / total_) : width;
  std::string bar(static_cast<size_t>(filled), '#');
  bar.resize(width, '-');
  std::fprintf(stderr, "\r%s [%s] %s\x1b[K", label_.c_str(), bar.c_str(), status().c_str());
  std::fflush(stderr);
  last_draw_ = std::chrono::steady_clock::now();
}

void Progress::tick() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (!finished_) {
    if (wake_.wait_for(lock, interval_, [&] { return finished_; })) break;
    if (mode_ == Mode::terminal) {
      draw();
      continue;
    }
    std::fprintf(stderr, "%s: %s\n", label_.c_str(), status().c_str());
    std::fflush(stderr);
  }
}

void Progress::advance(size_t shapes, size_t failed) {
  const std::lock_guard<std::mutex> lock(mutex_);
  done_ += shapes;
  failed_ += failed;
  // At most ten redraws a second.
  if (mode_ == Mode::terminal && std::chrono::steady_clock::now() - last_draw_ > std::chrono::milliseconds(100)) draw();
}

void Progress::print_line(const std::string& line) {
  const std::lock_guard<std::mutex> lock(mutex_);
  if (mode_ == Mode::terminal && !finished_) std::fputs("\r\x1b[K", stderr);
  std::fputs(line.c_str(), stderr);
  if (mode_ == Mode::terminal && !finished_) draw();
  std::fflush(stderr);
}

void Progress::finish() { stop(true); }
void Progress::abandon() { stop(false); }

void Progress::stop(bool closing_line) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (finished_) return;
    finished_ = true;
    if (mode_ == Mode::terminal && !closing_line) std::fputs("\r\x1b[K", stderr);
    if (mode_ != Mode::quiet && closing_line) {
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
      if (mode_ == Mode::terminal) std::fputs("\r\x1b[K", stderr);
      std::fprintf(stderr, "%s: %zu/%zu shapes done (%zu failed) in %.1f s, %.1f shapes/s\n", label_.c_str(),
                   before_ + done_, total_, failed_, elapsed, elapsed > 0 ? static_cast<double>(done_) / elapsed : 0.0);
      std::fflush(stderr);
    }
  }
  wake_.notify_all();
  if (ticker_.joinable()) ticker_.join();
}

}  // namespace keysmith::cli

#include "tools/cli.h"

namespace keysmith::cli {

void TerminalObserver::started(const std::string& label, size_t total, size_t resumed) {
  progress_ = std::make_unique<Progress>(label, total, resumed, Progress::mode_for(quiet_));
}

void TerminalObserver::advanced(size_t done, size_t failed) {
  if (progress_) progress_->advance(done, failed);
}

void TerminalObserver::finished() {
  if (progress_) progress_->finish();
  progress_.reset();
}

void TerminalObserver::failed() { progress_.reset(); }  // abandoned: the error says why

void TerminalObserver::line(Line kind, const std::string& text) {
  if (kind == Line::summary) {
    std::printf("%s\n", text.c_str());
    std::fflush(stdout);
    return;
  }
  const char* prefix = kind == Line::warning ? "warning: "
                       : kind == Line::note || kind == Line::kept ? "note: "
                       : kind == Line::time                      ? "time: "
                                                                 : "error: ";
  const std::string message = prefix + one_line(text) + "\n";
  if (progress_)
    progress_->print_line(message);
  else
    std::fputs(message.c_str(), stderr);
}

}  // namespace keysmith::cli
