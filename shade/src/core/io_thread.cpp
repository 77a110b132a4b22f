// The host I/O thread (the host side of the I/O stream of the paper's Algorithm 3): pread into
// caller-provided memory, with busy-time accounting.
#include "ooc/shade/core/io_thread.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <memory>

#include "ooc/format/error.h"

namespace ooc::shade {

IoThread::IoThread() : thread_([this] { Loop(); }) {}

IoThread::~IoThread() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  thread_.join();
  for (const File& f : files_) ::close(f.fd);
}

std::uint32_t IoThread::OpenFile(const std::filesystem::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);  // a FIFO must not block
  if (fd < 0) {
    const int err = errno;
    ThrowBadInput(path.string() + ": cannot open for reading: " + std::strerror(err));
  }
  std::lock_guard lock(mutex_);
  files_.push_back({fd, path.string()});
  return std::uint32_t(files_.size() - 1);
}

std::uint32_t IoThread::OpenFd(int fd, const std::string& name) {
  const int own = ::fcntl(fd, F_DUPFD_CLOEXEC, 0);
  if (own < 0) {
    const int err = errno;
    ThrowBadInput(name + ": cannot use the descriptor: " + std::strerror(err));
  }
  std::lock_guard lock(mutex_);
  files_.push_back({own, name});
  return std::uint32_t(files_.size() - 1);
}

std::future<void> IoThread::Read(std::uint32_t file, std::uint64_t offset, std::uint64_t size,
                                 std::byte* dst) {
  auto promise = std::make_shared<std::promise<void>>();
  std::future<void> future = promise->get_future();
  ReadThen(file, offset, size, dst, [promise](std::exception_ptr error) {
    if (error)
      promise->set_exception(error);
    else
      promise->set_value();
  });
  return future;
}

void IoThread::ReadThen(std::uint32_t file, std::uint64_t offset, std::uint64_t size, std::byte* dst,
                        std::function<void(std::exception_ptr)> done) {
  {
    std::lock_guard lock(mutex_);
    OOC_CHECK(file < files_.size() && !stopping_);
    queue_.push_back({file, offset, size, dst, std::move(done)});
  }
  wake_.notify_one();
}

void IoThread::Drain() {
  std::unique_lock lock(mutex_);
  idle_.wait(lock, [this] { return queue_.empty() && !working_; });
}

IoStats IoThread::stats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

void IoThread::Loop() {
  for (;;) {
    Request request;
    const File* file = nullptr;
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
      // The destructor drains the queue: a caller's destination and future stay honoured.
      if (queue_.empty()) return;
      request = std::move(queue_.front());
      queue_.pop_front();
      file = &files_[request.file];
      working_ = true;
    }
    Execute(request, *file);
    {
      std::lock_guard lock(mutex_);
      working_ = false;
      if (queue_.empty()) idle_.notify_all();
    }
  }
}

void IoThread::Execute(const Request& request, const File& file) {
  const auto start = std::chrono::steady_clock::now();
  std::exception_ptr error;
  std::uint64_t done = 0;
  try {
    while (done < request.size) {
      const std::uint64_t at = request.offset + done;
      // pread takes an off_t; a range past its limit cannot exist in the file.
      if (at > std::uint64_t(INT64_MAX) || at < request.offset) {
        ThrowBadInput(file.name + ": short read at byte offset " + std::to_string(request.offset) + ": got " +
                      std::to_string(done) + " of " + std::to_string(request.size) + " bytes");
      }
      const std::size_t chunk =
          std::size_t(std::min<std::uint64_t>(request.size - done, std::uint64_t{1} << 30));
      const ssize_t got = ::pread(file.fd, request.dst + done, chunk, off_t(at));
      if (got < 0) {
        if (errno == EINTR) continue;
        const int err = errno;
        ThrowBadInput(file.name + ": read of " + std::to_string(request.size) + " bytes at byte offset " +
                      std::to_string(request.offset) + " failed at byte " + std::to_string(at) + ": " +
                      std::strerror(err));
      }
      if (got == 0) {
        ThrowBadInput(file.name + ": short read at byte offset " + std::to_string(request.offset) + ": got " +
                      std::to_string(done) + " of " + std::to_string(request.size) + " bytes (end of file)");
      }
      done += std::uint64_t(got);
    }
  } catch (...) {
    error = std::current_exception();
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  {
    std::lock_guard lock(mutex_);
    ++stats_.requests;
    if (error) ++stats_.failures;
    stats_.bytes_read += done;
    stats_.busy_seconds += seconds;
  }
  if (request.done) request.done(error);
}

}  // namespace ooc::shade
