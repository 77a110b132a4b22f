// Logs and progress bars on stderr (stdout is for --json). Bars draw only on a TTY.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <string_view>

namespace ooc {

enum class LogLevel { kQuiet = 0, kWarn = 1, kInfo = 2, kDebug = 3 };
void SetLogLevel(LogLevel level);
LogLevel GetLogLevel();
void LogInfo(std::string_view message);
void LogWarn(std::string_view message);
void LogDebug(std::string_view message);

// One progress line: label, bar, percentage, the time since the step began and the time left at
// the rate so far ("ETA --:--" until some of the work is done), e.g.
//   "shading                  [###...] 10.0%  1:40 elapsed, ETA 15:00".
// Durations are m:ss, or h:mm:ss from an hour.
std::string ProgressLine(std::string_view label, std::uint64_t done, std::uint64_t total, double elapsed_s);

// A progress bar for one step (ProgressLine, redrawn at most every 0.1 s); silent unless stderr is
// a terminal and the level is >= kInfo.
class Progress {
 public:
  Progress(std::string label, std::uint64_t total);
  ~Progress();
  void Advance(std::uint64_t n = 1);
  void Set(std::uint64_t done);
  void Finish();

 private:
  void Draw(bool force);
  std::string label_;
  std::uint64_t total_, done_ = 0;
  bool enabled_, finished_ = false;
  std::chrono::steady_clock::time_point start_, last_draw_{};
};

}  // namespace ooc
