// Logging and progress bars on stderr (log.h).
#include "ooc/format/log.h"

#include <unistd.h>

#include <cstdio>
#include <mutex>

namespace ooc {
namespace {
LogLevel g_level = LogLevel::kInfo;
std::mutex g_mutex;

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

Progress::Progress(std::string label, std::uint64_t total)
    : label_(std::move(label)), total_(total), enabled_(isatty(2) && g_level >= LogLevel::kInfo) {}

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
  const double f = total_ ? double(done_) / double(total_) : 1.0;
  const int width = 30, filled = int(f * width + 0.5);
  std::string bar(std::size_t(filled), '#');
  bar.resize(width, '.');
  std::lock_guard<std::mutex> lock(g_mutex);
  std::fprintf(stderr, "\r%-24s [%s] %5.1f%%", label_.c_str(), bar.c_str(), 100.0 * f);
  std::fflush(stderr);
}

}  // namespace ooc
