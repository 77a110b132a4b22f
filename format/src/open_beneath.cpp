// OpenRegularBeneath: openat2 with RESOLVE_BENEATH, or an O_NOFOLLOW walk on kernels before 5.6.
#include "ooc/format/open_beneath.h"

#include <fcntl.h>
#include <linux/openat2.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "ooc/format/error.h"

namespace ooc {
namespace {

constexpr int kFileFlags = O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY;

BeneathFile Fail(BeneathError e, int err) {
  BeneathFile f;
  f.error = e;
  f.detail = std::strerror(err);
  return f;
}

BeneathError ClassOf(int err) {
  if (err == ENOENT || err == ENOTDIR) return BeneathError::kNotFound;
  if (err == EXDEV || err == ELOOP) return BeneathError::kEscapes;  // ELOOP: a symlink, refused
  return BeneathError::kOther;
}

// openat2, or -1 with errno ENOSYS where the kernel (or a seccomp filter) lacks it.
int OpenAt2(int root_fd, const char* path) {
  open_how how{};
  how.flags = kFileFlags;
  how.resolve = RESOLVE_BENEATH | RESOLVE_NO_MAGICLINKS;
  for (int attempt = 0;; ++attempt) {
    const long fd = ::syscall(SYS_openat2, root_fd, path, &how, sizeof how);
    // EAGAIN: a concurrent rename or mount raced the lookup; the kernel asks for a retry.
    if (fd < 0 && (errno == EINTR || (errno == EAGAIN && attempt < 8))) continue;
    return int(fd);
  }
}

// The fallback: one component at a time from the root, never following a symlink.
int WalkNoFollow(int root_fd, const std::filesystem::path& normal) {
  UniqueFd dir;
  int at = root_fd;
  auto part = normal.begin();
  for (auto next = std::next(part); next != normal.end(); part = next++) {
    dir = UniqueFd(::openat(at, part->c_str(), O_PATH | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC));
    if (!dir) return -1;
    at = dir.get();
  }
  return ::openat(at, part->c_str(), kFileFlags | O_NOFOLLOW);
}

const char* KindOf(mode_t mode) {
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISCHR(mode) || S_ISBLK(mode)) return "a device";
  if (S_ISSOCK(mode)) return "a socket";
  return "a file that is not a regular file";
}

// Keeps `fd` (now owned) only if it is a regular file.
BeneathFile RegularOnly(int fd) {
  BeneathFile f;
  f.fd = UniqueFd(fd);
  struct stat st {};
  if (::fstat(fd, &st) != 0) return Fail(BeneathError::kOther, errno);
  if (!S_ISREG(st.st_mode)) {
    f.fd = UniqueFd();
    f.error = BeneathError::kNotRegular;
    // "Is a directory" as open(2) would say for a write; the rest as OpenRegularBeneath's callers expect.
    f.detail = std::string(S_ISDIR(st.st_mode) ? std::strerror(EISDIR) : KindOf(st.st_mode)) +
               ", not a regular file";
  }
  return f;
}

}  // namespace

UniqueFd& UniqueFd::operator=(UniqueFd&& o) noexcept {
  if (this != &o) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = o.release();
  }
  return *this;
}

UniqueFd::~UniqueFd() {
  if (fd_ >= 0) ::close(fd_);
}

UniqueFd OpenDirectory(const std::string& dir) {
  UniqueFd fd(::open(dir.c_str(), O_PATH | O_DIRECTORY | O_CLOEXEC));
  if (!fd) ThrowBadArguments(dir + ": cannot open the folder: " + std::strerror(errno));
  return fd;
}

BeneathFile OpenRegularBeneath(int root_fd, std::string_view relative) {
  const std::filesystem::path p{std::string(relative)};
  const std::filesystem::path normal = p.lexically_normal();
  if (relative.empty() || relative.find('\0') != std::string_view::npos)
    return Fail(BeneathError::kNotFound, ENOENT);
  if (p.is_absolute() || normal.empty() || *normal.begin() == "..")
    return Fail(BeneathError::kEscapes, EXDEV);
  int fd = OpenAt2(root_fd, normal.c_str());
  if (fd < 0 && (errno == ENOSYS || errno == EPERM)) fd = WalkNoFollow(root_fd, normal);
  if (fd < 0) {
    const int err = errno;
    return Fail(ClassOf(err), err);
  }
  return RegularOnly(fd);
}

BeneathFile OpenRegular(const std::filesystem::path& path) {
  int fd;
  do fd = ::open(path.c_str(), kFileFlags);
  while (fd < 0 && errno == EINTR);
  if (fd < 0) {
    const int err = errno;
    return Fail(err == ENOENT || err == ENOTDIR ? BeneathError::kNotFound : BeneathError::kOther, err);
  }
  return RegularOnly(fd);
}

void CheckRegularOutput(const std::filesystem::path& path, std::string_view what) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return;  // absent (or unreachable: the write will say so)
  if (S_ISREG(st.st_mode)) return;
  ThrowWriteFailure(path.string() + ": refusing to write the " + std::string(what) + " over " +
                    KindOf(st.st_mode) + " (only a regular file or a new path is replaced)");
}

}  // namespace ooc
