// Logging and progress on stderr. Quiet mode silences progress and info, never
// warnings or errors.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

#include <fmt/format.h>

namespace penumbra {

enum class LogLevel { error = 0, warning = 1, info = 2, debug = 3 };

void set_log_level(LogLevel level);
LogLevel log_level();
void set_quiet(bool quiet);  // quiet: warnings and errors only, no progress
bool quiet();

void log_message(LogLevel level, const std::string& text);

template <class... Args>
void log_warning(fmt::format_string<Args...> f, Args&&... args) {
  log_message(LogLevel::warning, fmt::format(f, std::forward<Args>(args)...));
}
template <class... Args>
void log_info(fmt::format_string<Args...> f, Args&&... args) {
  log_message(LogLevel::info, fmt::format(f, std::forward<Args>(args)...));
}
template <class... Args>
void log_debug(fmt::format_string<Args...> f, Args&&... args) {
  log_message(LogLevel::debug, fmt::format(f, std::forward<Args>(args)...));
}

/// A percentage for one named stage on stderr: on a terminal redrawn at most
/// every 100 ms with the time left; in a log a line with the time left every
/// `log_period` seconds of a long stage (a run of hours, piped to a file,
/// shows it is alive and when it will end) and one when it is done. Shown at
/// --log-level info and above, never with --quiet. Thread safe: workers
/// call advance() from anywhere.
class Progress {
 public:
  static constexpr double kLogPeriod = 30;  // seconds between a log's lines
  Progress(std::string stage, std::uint64_t total, double log_period = kLogPeriod);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;
  void advance(std::uint64_t n = 1);
  void done();

 private:
  void draw(bool final);
  std::string stage_;
  std::uint64_t total_;
  std::atomic<std::uint64_t> count_{0};
  std::atomic<std::int64_t> last_draw_ms_{-1000};
  std::int64_t log_period_ms_;
  std::int64_t last_log_ms_ = 0;  // under the stderr lock
  std::chrono::steady_clock::time_point start_;
  std::mutex mutex_;
  bool finished_ = false;
};

/// Wall-clock stopwatch.
class Timer {
 public:
  Timer() : start_(std::chrono::steady_clock::now()) {}
  double seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }
  void reset() { start_ = std::chrono::steady_clock::now(); }

 private:
  std::chrono::steady_clock::time_point start_;
};

}  // namespace penumbra
