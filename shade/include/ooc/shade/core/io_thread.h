// The host I/O thread of the paper's "Out-of-core Shading" (the "I/O stream" of Algorithm 3): it
// reads byte ranges of archive files into memory the caller provides (a staging buffer the
// transfer queue then uploads) while the caller goes on computing.
//
// One thread, a FIFO queue of requests, completion by future or by callback. Reads use
// pread(2) in a loop (EINTR retried, partial reads continued). The thread measures the time it
// spends reading (busy) so the scheduler's stats can say how much I/O was hidden behind compute.
// Errors — a short read (the file ends inside the range) or a failed read (EIO, ...) — reach
// the waiter as ooc::Error kBadInput naming the file, the byte offset and the size.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <exception>
#include <filesystem>
#include <functional>
#include <future>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace ooc::shade {

struct IoStats {
  std::uint64_t requests = 0;  // completed, with or without error
  std::uint64_t failures = 0;
  std::uint64_t bytes_read = 0;
  double busy_seconds = 0;  // time spent inside reads
};

class IoThread {
 public:
  // Starts the thread.
  IoThread();
  // Finishes every queued request (their destinations are still written and their futures
  // and callbacks still complete), then joins the thread and closes the files.
  ~IoThread();
  IoThread(const IoThread&) = delete;
  IoThread& operator=(const IoThread&) = delete;

  // Opens `path` for reading and returns its id for Read. Thread-safe. Throws ooc::Error
  // kBadInput naming the path when it cannot be opened.
  std::uint32_t OpenFile(const std::filesystem::path& path);
  // The same for an open descriptor (duplicated; the caller keeps its own), so the reads go to
  // the very file that was validated, not to whatever the path names now. `name` is for messages.
  std::uint32_t OpenFd(int fd, const std::string& name);

  // Queues a read of `size` bytes at byte `offset` of file `file` into dst[0 .. size). The
  // future becomes ready when the bytes are in dst, or holds the ooc::Error. Preconditions: a
  // file id from OpenFile (OOC_CHECK), dst writable for size bytes until completion and
  // untouched by the caller meanwhile. Offsets and sizes may be anything (an out-of-range
  // range is a short-read error, never an out-of-bounds write). Thread-safe.
  std::future<void> Read(std::uint32_t file, std::uint64_t offset, std::uint64_t size, std::byte* dst);
  // The same with a callback, run on the I/O thread with nullptr on success or the error's
  // exception_ptr. The callback must not throw and must not block on this IoThread.
  void ReadThen(std::uint32_t file, std::uint64_t offset, std::uint64_t size, std::byte* dst,
                std::function<void(std::exception_ptr)> done);

  // Blocks until every request queued so far has completed.
  void Drain();
  // A snapshot of the counters. Thread-safe.
  IoStats stats() const;

 private:
  struct Request {
    std::uint32_t file;
    std::uint64_t offset, size;
    std::byte* dst;
    std::function<void(std::exception_ptr)> done;
  };
  struct File {
    int fd;
    std::string name;
  };
  void Loop();
  void Execute(const Request& request, const File& file);

  mutable std::mutex mutex_;
  std::condition_variable wake_, idle_;
  std::deque<Request> queue_;
  std::deque<File> files_;  // a deque: references stay valid while OpenFile appends
  bool stopping_ = false;
  bool working_ = false;
  IoStats stats_;
  std::thread thread_;
};

}  // namespace ooc::shade
