// Chunks read back from the archive being written (see archive_readback.h).
#include "ooc/prep/build/archive_readback.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "ooc/format/chunks.h"
#include "ooc/format/error.h"

namespace ooc::prep {

WrittenChunkReader::WrittenChunkReader(const std::filesystem::path& path) : path_(path) {
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0)
    ThrowWriteFailure(path.string() + ": cannot reopen the archive being written: " + std::strerror(errno));
}

WrittenChunkReader::~WrittenChunkReader() {
  if (fd_ >= 0) ::close(fd_);
}

std::string WrittenChunkReader::Where(const ChunkEntry& e) const {
  return path_.string() + ": chunk " + std::to_string(e.id) + " (" + ChunkKindName(e.kind) +
         ") at byte offset " + std::to_string(e.header_offset());
}

std::vector<std::byte> WrittenChunkReader::Read(const ChunkEntry& e) const {
  std::vector<std::byte> out = ReadPrefix(e, std::size_t(e.payload_bytes));
  if (Checksum64(out) != e.checksum) ThrowBadInput(Where(e) + ": checksum mismatch on read-back");
  return out;
}

std::vector<std::byte> WrittenChunkReader::ReadPrefix(const ChunkEntry& e, std::size_t bytes) const {
  std::vector<std::byte> out(std::min<std::size_t>(bytes, std::size_t(e.payload_bytes)));
  std::size_t done = 0;
  while (done < out.size()) {
    const ssize_t n = ::pread(fd_, out.data() + done, out.size() - done, off_t(e.payload_offset() + done));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0)
      ThrowBadInput(Where(e) + ": cannot read the payload back (" +
                    (n < 0 ? std::strerror(errno) : "end of file") + ")");
    done += std::size_t(n);
  }
  return out;
}

GeometryChunk WrittenGeometryChunks::Load(std::size_t c) const {
  OOC_CHECK(c < entries_.size());
  return DecodeGeometryChunk(reader_.Read(entries_[c]), reader_.Where(entries_[c]));
}

std::uint64_t WrittenGeometryChunks::LoadBytes() const {
  std::uint64_t largest = 0;
  for (const ChunkEntry& e : entries_) largest = std::max(largest, e.payload_bytes);
  return 2 * largest;
}

}  // namespace ooc::prep
