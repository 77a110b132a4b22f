// Errors that cross a library boundary: bad input, unsupported features, write failures and
// resource limits. Bugs are not Errors; they are OOC_CHECK failures.
//
// Nothing below main() exits the process: libraries throw ooc::Error, and each main (or the
// daemon's job boundary) turns it into a message and the exit code of its class.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

namespace ooc {

// Exit codes by failure class, the same for every program; documented in every --help.
enum class ExitCode : int {
  kOk = 0,
  kBadArguments = 1,
  kBadInput = 2,       // bad or unreadable input: scene, archive, graph, job
  kUnsupported = 3,    // a feature this build does not implement (newer format, unknown flag)
  kWriteFailure = 4,   // output could not be written
  kResourceLimit = 5,  // budget too small, graph id overflow
};

// The exit-code table each program's --help shows.
inline constexpr const char* kExitCodeHelp =
    "Exit codes: 0 ok, 1 bad arguments, 2 bad or unreadable input, 3 unsupported feature,\n"
    "            4 output/write failure, 5 resource limit (budget too small, graph overflow).";

class Error : public std::runtime_error {
 public:
  Error(ExitCode code, const std::string& message) : std::runtime_error(message), code_(code) {}
  ExitCode code() const { return code_; }

 private:
  ExitCode code_;
};

// Shorthands that say which class an error belongs to.
[[noreturn]] inline void ThrowBadInput(const std::string& m) { throw Error(ExitCode::kBadInput, m); }
[[noreturn]] inline void ThrowUnsupported(const std::string& m) { throw Error(ExitCode::kUnsupported, m); }
[[noreturn]] inline void ThrowWriteFailure(const std::string& m) { throw Error(ExitCode::kWriteFailure, m); }
[[noreturn]] inline void ThrowResourceLimit(const std::string& m) {
  throw Error(ExitCode::kResourceLimit, m);
}
[[noreturn]] inline void ThrowBadArguments(const std::string& m) { throw Error(ExitCode::kBadArguments, m); }

}  // namespace ooc

// A broken invariant is a bug: report where and abort. Never used for input validation.
#define OOC_CHECK(cond)                                                                             \
  do {                                                                                              \
    if (!(cond)) {                                                                                  \
      std::fprintf(stderr, "%s:%d: internal error: check failed: %s\n", __FILE__, __LINE__, #cond); \
      std::abort();                                                                                 \
    }                                                                                               \
  } while (0)
