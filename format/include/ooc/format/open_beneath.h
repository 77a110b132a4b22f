// Opening a file beneath a root directory, so a path checked once cannot be swapped for a symlink
// to somewhere else before it is read: the caller keeps the descriptor, not the path.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

namespace ooc {

// An owned file descriptor, closed on destruction. Move-only.
class UniqueFd {
 public:
  UniqueFd() = default;
  explicit UniqueFd(int fd) : fd_(fd) {}
  UniqueFd(UniqueFd&& o) noexcept : fd_(o.release()) {}
  UniqueFd& operator=(UniqueFd&& o) noexcept;
  ~UniqueFd();
  UniqueFd(const UniqueFd&) = delete;
  UniqueFd& operator=(const UniqueFd&) = delete;

  int get() const { return fd_; }
  explicit operator bool() const { return fd_ >= 0; }
  int release() {
    const int fd = fd_;
    fd_ = -1;
    return fd;
  }

 private:
  int fd_ = -1;
};

// Opens `dir` as a directory descriptor (O_PATH) for OpenRegularBeneath. Throws kBadArguments.
UniqueFd OpenDirectory(const std::string& dir);

enum class BeneathError {
  kNone,
  kNotFound,    // no such file (or a component is not a directory)
  kEscapes,     // it resolves outside the root (an absolute path, '..' or a symlink out of it)
  kNotRegular,  // a FIFO, device, socket or directory
  kOther,       // any other open failure (detail says which)
};

struct BeneathFile {
  UniqueFd fd;  // read-only, O_NONBLOCK (a FIFO opens without waiting for a writer), O_CLOEXEC
  BeneathError error = BeneathError::kNone;
  std::string detail;  // errno text when error != kNone
};

// Opens `relative` for reading beneath `root_fd`, refusing anything that is not a regular file.
// Uses openat2(RESOLVE_BENEATH | RESOLVE_NO_MAGICLINKS) where the kernel has it, so symlinks
// that stay beneath the root are followed; otherwise walks the components from root_fd with
// O_NOFOLLOW, so every symlink is refused (kEscapes). Safe on untrusted input.
BeneathFile OpenRegularBeneath(int root_fd, std::string_view relative);

// Opens `path` (a path from a command line, anywhere) for reading as OpenRegularBeneath does:
// non-blocking, so a FIFO never hangs the caller, and anything but a regular file is refused
// (kNotRegular). Never throws.
BeneathFile OpenRegular(const std::filesystem::path& path);

// Throws Error(kWriteFailure) naming `path` when it exists and is not a regular file (a device,
// FIFO, socket or directory, "DIR/" included). Outputs are written to a temporary beside the
// path and renamed over it, which would replace /dev/full with a file or leave the temporary in
// the directory; `what` says which output ("archive", "stats file").
void CheckRegularOutput(const std::filesystem::path& path, std::string_view what);

}  // namespace ooc
