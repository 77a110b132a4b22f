// Logging and progress bars on stderr (log.h).
#include "ooc/format/log.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <mutex>

namespace ooc {
namespace {
LogLevel g_level = LogLevel::kInfo;
std::mutex g_mutex;

std::string Duration(double s) {
  const long t = long(std::lround(std::max(0.0, s)));
  char buf[32];
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", t / 3600, t / 60 % 60, t % 60);
  else
    std::snprintf(buf, sizeof buf, "%ld:%02ld", t / 60, t % 60);
  return buf;
}

void Emit(const char* tag, std::string_view m) {
  std::lock_guard<std::mutex> lock(g_mutex);
  std::fprintf(stderr, "%s%.*s\n", tag, int(m.size()), m.data());
}
}  // namespace

void SetLogLevel(LogLevel level) { g_level = level; }
LogLevel GetLogLevel() { return g_level; }
void LogInfo(std::string_view m) {
  if (g_level >= LogLevel::kInfo) Emit("", m);
}
void LogWarn(std::string_view m) {
  if (g_level >= LogLevel::kWarn) Emit("warning: ", m);
}
void LogDebug(std::string_view m) {
  if (g_level >= LogLevel::kDebug) Emit("debug: ", m);
}

std::string ProgressLine(std::string_view label, std::uint64_t done, std::uint64_t total, double elapsed_s) {
  const double f = total ? std::min(1.0, double(done) / double(total)) : 1.0;
  const int width = 30, filled = int(f * width + 0.5);
  std::string bar(std::size_t(filled), '#');
  bar.resize(width, '.');
  char head[128];
  std::snprintf(head, sizeof head, "%-24.*s [%s] %5.1f%%  ", int(label.size()), label.data(), bar.c_str(),
                100.0 * f);
  const std::string eta = f > 0 ? Duration(elapsed_s * (1.0 - f) / f) : std::string("--:--");
  return head + Duration(elapsed_s) + " elapsed, ETA " + eta;
}

Progress::Progress(std::string label, std::uint64_t total)
    : label_(std::move(label)),
      total_(total),
      enabled_(isatty(2) && g_level >= LogLevel::kInfo),
      start_(std::chrono::steady_clock::now()) {}

Progress::~Progress() { Finish(); }

void Progress::Advance(std::uint64_t n) { Set(done_ + n); }

void Progress::Set(std::uint64_t done) {
  done_ = done;
  Draw(false);
}

void Progress::Finish() {
  if (finished_) return;
  finished_ = true;
  if (!enabled_) return;
  done_ = total_;
  Draw(true);
  std::lock_guard<std::mutex> lock(g_mutex);
  std::fputc('\n', stderr);
}

void Progress::Draw(bool force) {
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  if (!force && now - last_draw_ < std::chrono::milliseconds(100)) return;
  last_draw_ = now;
  const std::string line =
      ProgressLine(label_, done_, total_, std::chrono::duration<double>(now - start_).count());
  std::lock_guard<std::mutex> lock(g_mutex);
  // \033[K clears what a longer earlier line left (the ETA's width changes).
  std::fprintf(stderr, "\r%s\033[K", line.c_str());
  std::fflush(stderr);
}

}  // namespace ooc
