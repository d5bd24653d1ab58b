#include "util/log.h"

#include <cstdio>
#include <unistd.h>

namespace penumbra {
namespace {
std::atomic<int> g_level{int(LogLevel::info)};
std::atomic<bool> g_quiet{false};
std::mutex g_stderr_mutex;

/// Progress is information: --quiet and a --log-level below info hide it.
bool show_progress() { return !g_quiet.load() && g_level.load() >= int(LogLevel::info); }
}  // namespace

void set_log_level(LogLevel level) { g_level = int(level); }
LogLevel log_level() { return LogLevel(g_level.load()); }
void set_quiet(bool q) { g_quiet = q; }
bool quiet() { return g_quiet; }

void log_message(LogLevel level, const std::string& text) {
  if (int(level) > g_level.load()) return;
  if (level >= LogLevel::info && g_quiet) return;
  const char* prefix = level == LogLevel::error     ? "penumbra: error: "
                       : level == LogLevel::warning ? "penumbra: warning: "
                                                    : "penumbra: ";
  std::lock_guard lock(g_stderr_mutex);
  std::fprintf(stderr, "%s%s\n", prefix, text.c_str());
}

Progress::Progress(std::string stage, std::uint64_t total, double log_period)
    : stage_(std::move(stage)),
      total_(total),
      log_period_ms_(std::int64_t(log_period * 1000)),
      start_(std::chrono::steady_clock::now()) {}

Progress::~Progress() { done(); }

void Progress::advance(std::uint64_t n) {
  count_ += n;
  if (!show_progress()) return;
  const auto now = std::chrono::duration_cast<std::chrono::milliseconds>(
                       std::chrono::steady_clock::now() - start_).count();
  auto last = last_draw_ms_.load();
  if (now - last >= 100 && last_draw_ms_.compare_exchange_strong(last, now)) draw(false);
}

void Progress::done() {
  std::lock_guard lock(mutex_);
  if (finished_) return;
  finished_ = true;
  if (show_progress()) {
    count_ = total_;
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    std::lock_guard out(g_stderr_mutex);
    std::fprintf(stderr, "\r%-18s 100.0%%  %.2f s\n", stage_.c_str(), s);
  }
}

void Progress::draw(bool) {
  double pct = total_ ? 100.0 * double(count_.load()) / double(total_) : 100.0;
  if (pct > 100) pct = 100;
  // The time left at the rate so far, once there is a rate to go by.
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const std::uint64_t n = count_.load();
  char eta[48] = "";
  if (n > 0 && n < total_ && elapsed >= 1.0)
    std::snprintf(eta, sizeof eta, "  %.0f s left", elapsed * double(total_ - n) / double(n));
  std::lock_guard out(g_stderr_mutex);
  // A terminal gets the percentage redrawn in place; a log a line every
  // log period, besides the one done() writes.
  if (!isatty(STDERR_FILENO)) {
    const auto ms = std::int64_t(elapsed * 1000);
    if (ms - last_log_ms_ < log_period_ms_ || n >= total_) return;  // at the end, done()'s line says it
    last_log_ms_ = ms;
    std::fprintf(stderr, "%-18s %5.1f%%%s\n", stage_.c_str(), pct, eta);
    return;
  }
  std::fprintf(stderr, "\r%-18s %5.1f%%%s   ", stage_.c_str(), pct, eta);
  std::fflush(stderr);
}

}  // namespace penumbra
